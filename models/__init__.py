"""The shipped MJCF models, installed as the data package ``mobman_mj.models`` (see ``mobman_mj.resources``)."""
