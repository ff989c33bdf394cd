"""deploy.mcap: a wall-clock deploy (in-process world) read back with the mcap reader and
mcap-ros2-support's decoder, as Foxglove reads it."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from mcap.decoder import DecoderFactory as _Factory
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from wavego.assembly import RunConfig
from wavego.deploy import recording as rec
from wavego.deploy.run import deploy_episode
from wavego.sim.episodes import make_suite


class _JsonDecoder(_Factory):
    """JSON messages with a JSON Schema (Foxglove's ``json`` encoding)."""

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Any:
        if message_encoding == "json" and schema is not None and \
                schema.encoding == "jsonschema":
            return lambda data: json.loads(data)
        return None


def test_deploy_writes_an_mcap_of_commands_sensors_and_decisions(tmp_path: Path) -> None:
    episode = make_suite("id", 1, 0)[0]
    result = deploy_episode(episode, RunConfig(predictor="reference"), "sim", tmp_path,
                            max_s=2.0)
    audit_lines = (tmp_path / "audit.jsonl").read_text().splitlines()
    overruns = (tmp_path / "timing.jsonl").read_text().splitlines()
    with (tmp_path / "deploy.mcap").open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory(), _JsonDecoder()])
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = {c.topic: summary.schemas[c.schema_id] for c in channels.values()}
        counts: Counter[str] = Counter()
        images: list[np.ndarray] = []
        audits: list[dict[str, object]] = []
        times: list[int] = []
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            times.append(message.log_time)
            if channel.topic == rec.RGB:
                images.append(np.frombuffer(bytes(decoded.data), np.uint8).reshape(
                    decoded.height, decoded.width, 3))
            if channel.topic == rec.AUDIT:
                audits.append(decoded)
    assert set(channels) == {rec.CMD_VEL, rec.RGB, rec.DEPTH, rec.SCAN, rec.ODOM, rec.AUDIT,
                             rec.COMMAND, rec.OVERRUN}
    assert schemas[rec.CMD_VEL].name == "geometry_msgs/msg/Twist"
    assert schemas[rec.CMD_VEL].encoding == "ros2msg" and channels[rec.SCAN].message_encoding \
        == "cdr"
    assert schemas[rec.AUDIT].encoding == "jsonschema"
    assert counts[rec.CMD_VEL] == counts[rec.COMMAND] == result.ticks > 50
    assert counts[rec.AUDIT] == len(audit_lines) > 0
    assert counts[rec.OVERRUN] == len(overruns)
    assert 0 < counts[rec.RGB] == counts[rec.DEPTH] < result.ticks  # new frames only
    assert counts[rec.SCAN] > counts[rec.RGB]  # LiDAR at 20 Hz, camera at 10 Hz
    assert dict(counts) == {k: v for k, v in result.recorded.items() if v}
    assert images[0].shape[2] == 3 and images[0].std() > 0  # a real picture, not zeros
    schema = json.loads(schemas[rec.AUDIT].data)
    for row in audits:  # every record carries every field of its schema
        assert set(schema["required"]) <= set(row)
        assert row["veto"] in schema["properties"]["veto"]["enum"]
    assert audits == [json.loads(line) for line in audit_lines]
    assert min(times) > 1e18  # system-clock nanoseconds, as the plant's stamps
