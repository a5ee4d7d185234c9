"""The viewer in a real browser: Debian's chromium, headless, from file://, no network."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.viewer.page import write_viewer
from tests.viewer.support import COLOURS, rich_dataset

CAMERA = "observation.images.head"


def _open(page: Any, index_html: Path, episode: int = 0) -> None:
    page.goto(index_html.resolve().as_uri() + f"#episode={episode}")
    page.wait_for_function(
        "() => { const v = document.querySelector('video');"
        " return v === null || (v.readyState >= 2 && !v.seeking); }"
    )


def _seek_video(page: Any, seconds: float) -> None:
    """Seek the <video> itself, as a user dragging its time would."""
    page.evaluate(
        """async (t) => { const v = document.querySelector('video');
        await new Promise((r) => {
          v.addEventListener('seeked', r, {once: true}); v.currentTime = t; }); }""",
        seconds,
    )
    page.wait_for_timeout(50)


def _video_pixels(page: Any, shape: tuple[int, int]) -> np.ndarray:
    png = page.locator("video").screenshot()
    img = Image.open(io.BytesIO(png)).convert("RGB").resize((shape[1], shape[0]))
    return np.asarray(img).astype(np.int16)


def test_av1_video_decodes_and_a_seek_moves_cursor_and_plotted_time(
    tmp_path: Path, fixtures_dir: Path, browser_page: Any
) -> None:
    root = fixtures_dir / "lerobot-0.4.4-written/video"
    result = write_viewer(root, tmp_path / "view")
    page = browser_page
    _open(page, result.index_html, episode=1)  # episode 1: seconds 4..9 of the file
    cursor = page.locator("#cursor")
    assert float(cursor.get_attribute("data-time")) == 0.0
    x0 = float(cursor.get_attribute("x1"))
    _seek_video(page, 4.0 + 3.0)  # frame 6 of episode 1 (fps 2)
    assert abs(float(cursor.get_attribute("data-time")) - 3.0) < 1e-3
    assert cursor.get_attribute("data-frame") == "6"
    assert float(cursor.get_attribute("x1")) > x0 + 50
    assert page.locator("#readout").inner_text().startswith("frame 6 ·")
    assert "3.00 /" in page.locator("#time").inner_text()
    # The AV1 picture really decodes: it matches the frame the reader decodes (PyAV).
    expected = DatasetReader(root).episode(1).frames[CAMERA]
    shown = _video_pixels(page, expected.shape[1:3])
    err6 = np.abs(shown - expected[6]).mean()
    err0 = np.abs(shown - expected[0]).mean()
    assert err6 < 12 and err0 > err6 + 5, (err6, err0)
    assert page.errors == []


def test_switching_episodes_loads_the_other_video(tmp_path: Path, browser_page: Any) -> None:
    root = rich_dataset(tmp_path / "ds")  # one video file per episode, one colour each
    result = write_viewer(root, tmp_path / "view")
    page = browser_page
    _open(page, result.index_html, episode=0)
    first_src = page.locator("video").get_attribute("src")
    colour = _video_pixels(page, (32, 48)).reshape(-1, 3).mean(0)
    assert np.abs(colour - COLOURS[0]).max() < 25
    page.locator('#episodes tr[data-episode="1"]').click()
    page.wait_for_function(
        "() => { const v = document.querySelector('video');"
        " return v.readyState >= 2 && !v.seeking && document.querySelector('#episodes tr.current')"
        ".dataset.episode === '1'; }"
    )
    assert page.locator("video").get_attribute("src") != first_src
    assert page.locator("#ep-title").inner_text().startswith("Episode 1")
    colour = _video_pixels(page, (32, 48)).reshape(-1, 3).mean(0)
    assert np.abs(colour - COLOURS[1]).max() < 25, colour
    # The discrete action is labelled, NaN state shows as absent, reward and ingest panel.
    _seek_video(page, 0.25)
    readout = page.locator("#readout").inner_text()
    assert "frame 1" in readout and "size_left —" in readout and "action B" in readout
    assert "No frame of this recording was dropped." in page.locator("#ingest").inner_text()
    assert page.locator("#plot rect.absent").count() == 1  # frame 1 of size_left is NaN
    assert "Grey: no value" in page.locator("#plot-note").inner_text()
    assert page.evaluate("document.documentElement.scrollWidth") <= 1280
    assert page.errors == []


def test_image_mode_scrub_shows_the_frame(
    tmp_path: Path, fixtures_dir: Path, browser_page: Any
) -> None:
    result = write_viewer(fixtures_dir / "lerobot-0.4.4-written/image", tmp_path / "view")
    page = browser_page
    _open(page, result.index_html, episode=2)
    page.evaluate(
        "() => { const s = document.querySelector('#scrub'); s.value = '2.5';"
        " s.dispatchEvent(new Event('input')); }"
    )
    img = page.locator("img.frame")
    page.wait_for_function("() => document.querySelector('img.frame').complete")
    assert img.get_attribute("src").endswith("episode-000002/000005.png")
    assert page.evaluate("document.querySelector('img.frame').naturalWidth") == 64
    assert page.locator("#cursor").get_attribute("data-frame") == "5"
    assert page.errors == []


def test_passthrough_h264_plays_in_chromium(tmp_path: Path, browser_page: Any) -> None:
    """A recording's own H.264 packets, remuxed by ingest, decode in the browser."""
    from dockrl.pipeline.stages.ingest import ingest
    from tests.mcap_builders import (
        TOPICS,
        as_video,
        docking_messages,
        topic_map_toml,
        write_protobuf,
    )

    msgs = as_video(docking_messages(10, camera=(48, 64)), "h264", gop=4)
    rec = write_protobuf(tmp_path / "rec.mcap", msgs)
    tmap = tmp_path / "map.toml"
    tmap.write_text(topic_map_toml("protobuf"))
    report = ingest([rec], tmap, tmp_path / "ds").report
    assert report["files"][0]["video"][TOPICS["image"]]["passthrough_frames"] == 10
    result = write_viewer(tmp_path / "ds", tmp_path / "view")
    page = browser_page
    _open(page, result.index_html, episode=0)
    assert page.evaluate("document.querySelector('video').readyState") >= 2
    _seek_video(page, 0.65)  # frame 6 at fps 10
    expected = DatasetReader(tmp_path / "ds").episode(0).frames[CAMERA]
    shown = _video_pixels(page, expected.shape[1:3])
    err6 = np.abs(shown - expected[6]).mean()
    err0 = np.abs(shown - expected[0]).mean()
    assert err6 < 12 and err0 > err6 + 3, (err6, err0)
    assert page.errors == []


def test_a_codec_the_browser_cannot_play_is_named(tmp_path: Path, browser_page: Any) -> None:
    """Chromium has no H.265 decoder: the viewer says so, naming the codec."""
    from dockrl.pipeline.stages.ingest import ingest
    from tests.mcap_builders import as_video, docking_messages, topic_map_toml, write_protobuf

    rec = write_protobuf(
        tmp_path / "rec.mcap", as_video(docking_messages(6, camera=(48, 64)), "h265", gop=3)
    )
    tmap = tmp_path / "map.toml"
    tmap.write_text(topic_map_toml("protobuf"))
    ingest([rec], tmap, tmp_path / "ds")
    result = write_viewer(tmp_path / "ds", tmp_path / "view")
    page = browser_page
    page.goto(result.index_html.resolve().as_uri() + "#episode=0")
    page.wait_for_selector("#cameras .warn")
    assert (
        page.locator("#cameras .warn")
        .inner_text()
        .startswith("this browser cannot play hevc video: ")
    )
