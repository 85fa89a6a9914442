"""The shipped scenario files, installed as the data package ``mobman_mj.scenarios`` (see ``mobman_mj.resources``).

Each ``<name>.toml`` is a scenario; each ``<name>.py`` beside it is a short script that runs it.
"""
