"""The rerun recording of a master-tool session: R(t), its factors, the left instrument,
the clutch, the surgeme and the task's steps, read back from the .rrd file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import inputs
from console.cli import main
from console.record import SCALING_SCALARS
from console.session import Session, SessionConfig


@pytest.fixture(scope="module")
def master_file(short_master_file: Path) -> Path:
    return short_master_file


def _replay_rrd(capsys, session_file: Path, rrd: Path, *extra: str) -> None:
    code = main(["replay", str(session_file), "--headless", "--rrd", str(rrd), *extra])
    _, err = capsys.readouterr()
    assert code == 0, err
    assert rrd.stat().st_size > 0


def _entities(rrd: Path) -> dict[str, list]:
    """Entity path -> the record batches of its chunks."""
    from rerun.chunk import RrdReader

    out: dict[str, list] = {}
    for chunk in RrdReader(rrd).store().stream().to_chunks():
        batch = chunk.to_record_batch()
        path = batch.schema.metadata[b"rerun:entity_path"].decode()
        out.setdefault(path, []).append(batch)
    return out


def _scalars(batches: list) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time [s], value) of a scalar entity's rows, in time order."""
    t, v = [], []
    for b in batches:
        t += [x.value * 1e-9 for x in b.column("sim_time")]
        v += [row[0] for row in b.column("Scalars:scalars").to_pylist()]
    order = np.argsort(t, kind="stable")
    return np.asarray(t)[order], np.asarray(v, dtype=np.float64)[order]


def test_the_recording_holds_every_factor_and_the_left_instrument(capsys, master_file, tmp_path):
    rrd = tmp_path / "m.rrd"
    _replay_rrd(capsys, master_file, rrd)
    entities = _entities(rrd)
    for name in SCALING_SCALARS:
        assert f"/scaling/{name}" in entities, name
    for path in (
        "/scaling/mode",
        "/teleop/left/tip",
        "/teleop/left/tip_trail",
        "/teleop/clutch",
        "/teleop/surgeme",
        "/teleop/surgeme_label",
        "/task/step",
        "/task/step_index",
        "/task/critical_areas",
        "/task/handover",
        "/robot/tip",  # as in any session
    ):
        assert path in entities, path

    # R(t) once per master sample, as the session computed it.
    session = Session(SessionConfig(), driver=inputs.for_file(master_file), name="again")
    session.run()
    teleop = session.teleop
    assert teleop is not None
    t_s, ratio = _scalars(entities["/scaling/ratio"])
    assert len(ratio) == teleop.stats.samples
    np.testing.assert_allclose(ratio, teleop.stats.ratios)
    assert np.all(np.diff(t_s) > 0) and t_s[-1] == pytest.approx(teleop.state.t_s)
    # The clutch as 0/1, with a press in it.
    _, clutch = _scalars(entities["/teleop/clutch"])
    assert set(np.unique(clutch)) <= {0.0, 1.0} and clutch.max() == 1.0
    _, step = _scalars(entities["/task/step_index"])
    assert step[0] == 0 and step[-1] == teleop.monitor.index >= 1


def test_fixed_scaling_records_the_ratio_alone(capsys, master_file, tmp_path):
    rrd = tmp_path / "fixed.rrd"
    _replay_rrd(capsys, master_file, rrd, "--scaling", "fixed")
    entities = _entities(rrd)
    _, ratio = _scalars(entities["/scaling/ratio"])
    np.testing.assert_allclose(ratio, 0.2)
    assert "/scaling/alpha_s" not in entities and "/scaling/gamma_m" not in entities
    assert "/teleop/surgeme" not in entities  # no recognizer: the recording's labels only
    assert "/teleop/surgeme_label" in entities


def test_a_hand_session_records_no_scaling(capsys, all_commands_session, tmp_path):
    rrd = tmp_path / "h.rrd"
    _replay_rrd(capsys, all_commands_session, rrd)
    paths = set(_entities(rrd))
    assert "/robot/tip" in paths and "/hands/left/joints" in paths
    assert not any(p.startswith(("/scaling", "/teleop", "/task")) for p in paths)
