"""The real-recordings corpus as test cases: every input, its topic map, its outcome.

Each corpus input (a file, or a bag directory counted once) either ingests
with its map under ``tests/corpus_maps/`` into ``frames`` frames, or fails
with a one-line error matching ``error``. The corpus is read in place
(``tests/conftest.py::real_recordings_dir``), never copied.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

MAPS = Path(__file__).resolve().parent / "corpus_maps"


@dataclass(frozen=True)
class Case:
    """One corpus input: ``map`` under tests/corpus_maps, ``frames`` or an ``error`` regex."""

    map: str
    frames: int | None = None
    error: str | None = None
    episodes: int = 1

    @property
    def map_path(self) -> Path:
        return MAPS / self.map


#: corpus-relative input -> case (every input of the corpus must be listed).
CASES: dict[str, Case] = {
    "corrupt-mcap-keelson-klog/2024-05-15.mcap": Case(
        "generic.toml", error=r"not an MCAP file \(bad magic\)"
    ),
    "json-mcap-depthai-lz4/recording.mcap": Case("depthai-video.toml", frames=124),
    "json-mcap-lichtblick-camera/custom-camera-model.mcap": Case(
        "lichtblick-camera.toml", frames=10
    ),
    "json-mcap-lichtblick-logs/example.mcap": Case("lichtblick-mouse.toml", frames=111),
    "json-mcap-lichtblick-logs/example_logs.mcap": Case("lichtblick-logs.toml", frames=111),
    "json-mcap-resim-odometry/recording.mcap": Case("resim-odometry.toml", frames=129),
    "other-mcap-datatamer/test_sample_0_7.mcap": Case(
        "datatamer.toml", error=r"topic channel[AB]: unknown message encoding 'data_tamer'"
    ),
    "protobuf-mcap-keelson-ais/test.mcap": Case("keelson-ais.toml", frames=1451),
    "protobuf-mcap-rerun/foxglove_log.mcap": Case("foxglove-log.toml", frames=6),
    "protobuf-mcap-rerun/simple-protobuf.mcap": Case("simple-protobuf.toml", frames=291),
    "protobuf-mcap-rerun/simple_protobuf_vec3.mcap": Case("vec3.toml", frames=5),
    "protobuf-mcap-rplidar/out.mcap": Case("rplidar.toml", frames=256),
    "ros1-bag-evo-tf/tf_example.bag": Case("tf.toml", frames=517),
    "ros1-bag-inorbit-sensors/fake_sensors_sample.bag": Case("inorbit-sensors.toml", frames=9),
    "ros1-bag-tilt-laser/tilt_laser.bag": Case("tilt-laser.toml", frames=710),
    "ros2-db3-evo-tf": Case("tf.toml", frames=517),
    "ros2-db3-inorbit-sensors": Case("inorbit-sensors.toml", frames=16),
    "ros2-db3-rosbag2-cdr-test": Case("cdr-test.toml", frames=4),
    "ros2-db3-rosbag2-talker": Case("talker-db3.toml", frames=10),
    "ros2-db3-turtle-cmd-vel/turtle_cmd_vel.mcap": Case("turtle-cmd-vel.toml", frames=113),
    "ros2-mcap-evo-nav2/nav2_turtlebot.mcap": Case("nav2.toml", frames=2559),
    "ros2-mcap-nosummary-image/sample.mcap": Case(
        "nosummary-image.toml",
        error=r"topic /camera/image: log_time 1779174000000000000: cannot decode the png image "
        r"\(70 bytes\): chunk IDAT at byte 33: CRC mismatch",
    ),
    "ros2-mcap-plotjuggler-tests/test_bad_schema.mcap": Case("pj-bad-schema.toml", frames=10),
    "ros2-mcap-plotjuggler-tests/test_embedded_timestamp.mcap": Case(
        "pj-embedded-timestamp.toml", error=r"topic /stamped/value: cannot decode the message"
    ),
    "ros2-mcap-plotjuggler-tests/test_empty_channel.mcap": Case("pj-empty-channel.toml", frames=50),
    "ros2-mcap-plotjuggler-tests/test_large_arrays.mcap": Case("pj-large-arrays.toml", frames=30),
    "ros2-mcap-plotjuggler-tests/test_large_file.mcap": Case("pj-large-file.toml", frames=1000),
    "ros2-mcap-plotjuggler-tests/test_publish_vs_log_time.mcap": Case(
        "pj-publish-vs-log-time.toml", frames=50
    ),
    "ros2-mcap-plotjuggler-tests/test_unsupported_encoding.mcap": Case(
        "pj-unsupported-encoding.toml", frames=10
    ),
    "ros2-mcap-rerun-sensor-msgs/rosbag2_2025_09_10-13_03_56_0.mcap": Case(
        "rerun-sensors.toml", frames=3
    ),
    "ros2-mcap-rosbag2-cdr-test": Case("cdr-test.toml", frames=4),
    "ros2-mcap-rosbag2-services/topics_and_services.mcap": Case("services.toml", frames=6),
    "ros2-mcap-rosbag2-talker": Case("talker-mcap.toml", frames=10),
}


def ok_cases() -> dict[str, Case]:
    """The inputs that ingest."""
    return {k: c for k, c in CASES.items() if c.error is None}
