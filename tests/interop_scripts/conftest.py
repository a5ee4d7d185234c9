"""Scripts here run under the lerobot venv's python; pytest must not import them."""

collect_ignore_glob = ["*.py"]
