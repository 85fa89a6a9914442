"""mkdocs hook (``hooks:`` in mkdocs.yml): the pages that are not files under docs/.

* ``reference/*.md``: generated at build time by ``scripts/gen_docs.py`` from the declarations the code uses
  (the argparse parsers, the scenario's dataclasses, the gains, the fault kinds, the sweep file's keys);
* ``index.md``: the README itself, its links into ``docs/`` made relative to the site.

Nothing generated is committed: the site always shows what the code declares.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent


def _gen_docs():
    spec = importlib.util.spec_from_file_location("gen_docs", ROOT / "scripts" / "gen_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def readme_as_home(text: str) -> str:
    """The README as the site's home page: ``docs/x`` links relative to the site, other repository files as is."""
    return re.sub(r"\]\(docs/", "](", text)


def on_files(files: Files, config) -> Files:
    for path, text in _gen_docs().generate().items():
        files.append(File.generated(config, path, content=text))
    files.append(File.generated(config, "index.md", content=readme_as_home((ROOT / "README.md").read_text())))
    return files
