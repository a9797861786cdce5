"""The web viewer in a real browser: load the page, click a control, see the server react.

Headless Chromium (the system's, driven by Playwright) loads the viser page of a paused
replay; the tests click GUI controls by their labels and poll the *server's* session
for the effect, with a bounded timeout. Runs as root in CI, hence --no-sandbox.
"""

from __future__ import annotations

import contextlib
import errno
import shutil
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from console.errors import ConsoleError
from console.viewer import Viewer, format_status, geom_mesh

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
PAGE_TIMEOUT_MS = 60_000
EFFECT_TIMEOUT_S = 30.0


def wait_until(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Poll `predicate` until it holds; fail naming `what` after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(0.05)


@pytest.fixture
def session_path(request: pytest.FixtureRequest) -> Path:
    """A recorded hand session: the shipped one, else a synthetic one."""
    import recordings

    path: Path = recordings.DEFAULT_SESSION
    if not path.exists():
        path = request.getfixturevalue("all_commands_session")  # tests/conftest.py, in tmp_path
    return path


@pytest.fixture
def session_factory(session_path: Path) -> Callable[[], Any]:
    """The real pipeline on a recorded session."""
    import inputs
    from console.session import Session, SessionConfig

    path = session_path

    def make() -> Session:
        return Session(SessionConfig(), driver=inputs.for_file(path), name=path.stem)

    return make


@pytest.fixture
def viewer(session_factory: Callable[[], Any]) -> Iterator[Viewer]:
    v = Viewer(session_factory, host="127.0.0.1", port=0, paused=True).start()
    try:
        yield v
    finally:
        v.stop()


@contextlib.contextmanager
def _open_page(url: str) -> Iterator[Any]:
    """A headless Chromium page with `url` loaded and its 3D canvas visible."""
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("no `chromium` on PATH (Debian package `chromium`); browser test not run")
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="playwright is not installed (pip install playwright)"
    )
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        try:
            pg = browser.new_page()
            pg.set_default_timeout(PAGE_TIMEOUT_MS)
            pg.goto(url)
            pg.locator("canvas").first.wait_for(state="visible")
            yield pg
        finally:
            browser.close()


@pytest.fixture
def page(viewer: Viewer) -> Iterator[Any]:
    """A headless Chromium page with the viewer loaded and its 3D canvas visible."""
    with _open_page(viewer.url) as pg:
        yield pg


def _text_input(page: Any, label: str) -> Any:
    """A read-only text's input, found by its label's row (viser's label points at no
    input: its `for` is not the input's id)."""
    return page.locator(
        f"xpath=//label[text()='{label}']"
        "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input"
    )


def test_play_button_starts_the_replay_on_the_server(viewer: Viewer, page: Any) -> None:
    player = viewer.player
    assert player is not None and not player.is_playing
    assert player.session.t_s == 0.0
    page.get_by_role("button", name="Play", exact=True).click()
    wait_until(
        lambda: player.session.t_s > 0.2, EFFECT_TIMEOUT_S, "session time to advance after Play"
    )
    assert player.is_playing
    # The button now offers the opposite action, and pausing stops the replay.
    page.get_by_role("button", name="Pause", exact=True).click()
    wait_until(lambda: not player.is_playing, EFFECT_TIMEOUT_S, "the replay to pause")


def test_emergency_stop_button_halts_the_robot_and_clear_releases_it(
    viewer: Viewer, page: Any
) -> None:
    from sim.command import RobotStatus

    player = viewer.player
    assert player is not None
    page.get_by_role("button", name="EMERGENCY STOP").click()
    # Paused: nothing ticks, so the effect is the click's own, not the next frame's.
    wait_until(lambda: player.session.estopped, EFFECT_TIMEOUT_S, "the session to be e-stopped")
    assert player.session.robot_state().status is RobotStatus.ESTOP
    assert not player.is_playing
    page.get_by_role("button", name="Clear e-stop").click()
    wait_until(lambda: not player.session.estopped, EFFECT_TIMEOUT_S, "the e-stop to clear")
    assert player.session.robot_state().status is RobotStatus.OK


def test_target_dropdown_sets_the_sessions_target(viewer: Viewer, page: Any) -> None:
    player = viewer.player
    assert player is not None
    names = player.session.plan.target_names
    if len(names) < 2:
        pytest.skip("the plan has a single target")
    other = names[1]
    # Mantine renders the dropdown as a labelled textbox; pick the option by its text.
    page.get_by_label("Target").first.click()
    page.get_by_role("option", name=other, exact=True).click()
    wait_until(lambda: player.session.target.name == other, EFFECT_TIMEOUT_S, f"target {other}")


def test_robot_status_shows_the_last_stop_after_the_robot_is_ok_again(
    viewer: Viewer, page: Any
) -> None:
    player = viewer.player
    assert player is not None
    if not hasattr(player.session, "last_stop"):
        pytest.skip("this session has no `last_stop` yet")
    page.get_by_role("button", name="EMERGENCY STOP").click()
    wait_until(lambda: player.session.estopped, EFFECT_TIMEOUT_S, "the session to be e-stopped")
    page.get_by_role("button", name="Clear e-stop").click()
    wait_until(lambda: not player.session.estopped, EFFECT_TIMEOUT_S, "the e-stop to clear")
    status = _text_input(page, "Robot status")
    wait_until(
        lambda: status.input_value().startswith("ok — last stop at 0.00 s: emergency stop"),
        EFFECT_TIMEOUT_S,
        "the page's robot status to show the cleared emergency stop",
    )


def test_two_stage_switch_hands_the_needle_to_the_marker(session_path: Path) -> None:
    """Hands and marker attached (the marker has sent nothing yet): the switch is on the
    page, and choosing "marker" there makes the marker move the needle on the server."""
    import inputs
    from console.commands import Source
    from console.handover import HandoverMode
    from console.session import Session, SessionConfig

    def two_stage() -> Session:
        return Session(
            SessionConfig(),
            driver=inputs.for_file(session_path),
            name="two-stage",
            streams=("hands", "marker"),
        )

    with Viewer(two_stage, host="127.0.0.1", port=0, paused=True) as v, _open_page(v.url) as pg:
        player = v.player
        assert player is not None and player.session.two_stage
        assert player.session.owner is Source.GESTURE
        owner = _text_input(pg, "Owner")
        wait_until(
            lambda: owner.input_value().startswith("gesture · "),
            EFFECT_TIMEOUT_S,
            "the page to show that the gestures move the needle",
        )
        pg.get_by_label("Moves the needle").first.click()
        pg.get_by_role("option", name="marker", exact=True).click()
        wait_until(
            lambda: player.session.handover_mode is HandoverMode.MARKER,
            EFFECT_TIMEOUT_S,
            "the session's switch to be set to marker",
        )
        assert player.session.owner is Source.MARKER  # nothing engaged: at once
        wait_until(
            lambda: owner.input_value().startswith("marker · "),
            EFFECT_TIMEOUT_S,
            "the page to show that the marker moves the needle",
        )


# -- without a browser -----------------------------------------------------------------------


def _state(status: Any, message: str = "") -> Any:
    from sim.command import RobotState

    zeros = np.zeros(7)
    tip = np.zeros(3)
    return RobotState(0.0, zeros, zeros, tip, tip, tip, status, message)


@dataclass(frozen=True)
class _Stop:
    t_s: float
    kind: str
    message: str


def test_status_text_names_the_last_stop() -> None:
    from sim.command import RobotStatus

    ok = _state(RobotStatus.OK)
    assert format_status(ok) == "ok"
    stop = _Stop(3.421, "not_reachable", "near singularity (sigma_min 0.01)")
    assert (
        format_status(ok, stop)
        == "ok — last stop at 3.42 s: not reachable: near singularity (sigma_min 0.01)"
    )
    estopped = _state(RobotStatus.ESTOP, "emergency stop")
    assert (
        format_status(estopped, _Stop(1.0, "estop", "emergency stop"))
        == "estop: emergency stop — last stop at 1.00 s: emergency stop"
    )


def test_viewer_status_shows_a_stop_the_robot_recovered_from(
    session_factory: Callable[[], Any],
) -> None:
    v = Viewer(session_factory, port=0, paused=True).start()
    try:
        player = v.player
        assert player is not None
        if not hasattr(player.session, "last_stop"):
            pytest.skip("this session has no `last_stop` yet")
        player.emergency_stop()
        player.clear_emergency_stop()
        wait_until(
            lambda: v._status.value == "ok — last stop at 0.00 s: emergency stop",
            EFFECT_TIMEOUT_S,
            "the status to show the cleared emergency stop",
        )
    finally:
        v.stop()


def test_one_update_reads_the_robot_state_once(session_factory: Callable[[], Any]) -> None:
    v = Viewer(session_factory, port=0, paused=True).start()
    try:
        player = v.player
        assert player is not None
        with player.lock:  # the update thread waits meanwhile
            session = player.session
            calls: list[None] = []
            read = session.robot_state
            session.robot_state = lambda: calls.append(None) or read()
            v._update(session)
            del session.robot_state
        assert len(calls) == 1
    finally:
        v.stop()


# TEST-NET-3 (RFC 5737): never an address of this machine, so binding it fails; nothing
# is sent to it.
NOT_HERE = "203.0.113.7"


def test_an_address_not_on_this_machine_is_a_console_error(
    session_factory: Callable[[], Any],
) -> None:
    v = Viewer(session_factory, host=NOT_HERE, port=8080, paused=True)
    with pytest.raises(ConsoleError, match=rf"^cannot serve on {NOT_HERE}:8080: \S"):
        v.start()
    assert v.server is None and v.player is None
    v.stop()  # still idempotent


def test_a_port_not_permitted_is_a_console_error(
    session_factory: Callable[[], Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(self: socket.socket, addr: Any) -> None:
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(socket.socket, "bind", refuse)
    v = Viewer(session_factory, host="127.0.0.1", port=80, paused=True)
    with pytest.raises(ConsoleError, match=r"^cannot serve on 127\.0\.0\.1:80: Permission denied$"):
        v.start()
    assert v.server is None


def test_a_busy_port_moves_on_to_the_next_one(session_factory: Callable[[], Any]) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        taken = busy.getsockname()[1]
        v = Viewer(session_factory, port=taken, paused=True).start()
        try:
            assert v.port != taken
        finally:
            v.stop()


def test_viewer_binds_localhost_by_default(session_factory: Callable[[], Any]) -> None:
    v = Viewer(session_factory, port=0, paused=True)
    assert v.host == "127.0.0.1"
    v.start()
    try:
        assert v.server is not None and v.server.get_host() == "127.0.0.1"
        port = v.port
        assert port != 0
        assert v.url == f"http://127.0.0.1:{port}"
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            pass
        # Not on the machine's other addresses (where it has one that is not loopback).
        other = _non_loopback_address()
        if other is not None:
            with pytest.raises(OSError), socket.create_connection((other, port), timeout=2):
                pass
    finally:
        v.stop()


def _non_loopback_address() -> str | None:
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.1", 9))  # TEST-NET-1: no packet is sent for a UDP connect
            addr = s.getsockname()[0]
    except OSError:
        return None
    return None if addr.startswith("127.") else addr


def test_viewer_updates_the_scene_as_the_session_plays(session_factory: Callable[[], Any]) -> None:
    v = Viewer(session_factory, port=0, paused=True).start()
    try:
        player = v.player
        assert player is not None
        player.play()
        wait_until(lambda: player.session.t_s > 0.3, EFFECT_TIMEOUT_S, "the replay to advance")
        assert v.update_error is None
        player.restart()
        wait_until(
            lambda: player.generation == 1 and player.session.t_s > 0.0,
            EFFECT_TIMEOUT_S,
            "the restarted replay to advance",
        )
        assert v.update_error is None
    finally:
        v.stop()


@pytest.mark.parametrize(
    ("geom_type", "size", "half_extent"),
    [
        (mujoco.mjtGeom.mjGEOM_BOX, (0.1, 0.2, 0.3), (0.1, 0.2, 0.3)),
        (mujoco.mjtGeom.mjGEOM_SPHERE, (0.05, 0, 0), (0.05, 0.05, 0.05)),
        (mujoco.mjtGeom.mjGEOM_ELLIPSOID, (0.09, 0.11, 0.07), (0.09, 0.11, 0.07)),
        (mujoco.mjtGeom.mjGEOM_CAPSULE, (0.06, 0.158, 0), (0.06, 0.06, 0.218)),
        (mujoco.mjtGeom.mjGEOM_CYLINDER, (0.07, 0.1, 0), (0.07, 0.07, 0.1)),
    ],
)
def test_geom_meshes_fill_their_mujoco_size(
    geom_type: int, size: tuple, half_extent: tuple
) -> None:
    mesh = geom_mesh(geom_type, size)
    assert mesh is not None
    verts, faces = mesh
    np.testing.assert_allclose(verts.max(axis=0), half_extent, atol=1e-6)
    np.testing.assert_allclose(verts.min(axis=0), -np.asarray(half_extent), atol=1e-6)
    assert faces.max() < len(verts)
    # Closed and outward: the signed volume is positive.
    a, b, c = (verts[faces[:, k]].astype(np.float64) for k in range(3))
    assert np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6 > 0


def test_plane_is_not_a_mesh() -> None:
    assert geom_mesh(mujoco.mjtGeom.mjGEOM_PLANE, (2, 2, 0.05)) is None
