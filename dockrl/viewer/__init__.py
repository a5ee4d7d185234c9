"""``dockrl view``: a static, self-contained viewer of a LeRobot v3.0 dataset.

``data.py`` extracts what the page shows (reading only ``datasets``);
``page.py`` writes ``index.html`` from the packaged template ``viewer.html``.
"""

from dockrl.viewer.page import ViewerResult, write_viewer

__all__ = ["ViewerResult", "write_viewer"]
