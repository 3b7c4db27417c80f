"""Property-based sessions (issue 29 item 2): pre-processing holds on sessions drawn at random.

Each case draws one session from a seed (``tests/helpers/property_sessions.py``): mimic's own
simulator across its options (rates 20-400 Hz, message types, formats, families, stamp clocks,
forward fill and bursts, pre-cut windows, occlusions, dropout, tumbling, world axes) or the
independent generator (``shared/tools/independent_session.py``, standard and paper modes), then
perturbs the files it wrote (rotated about z, stretches dropped, forward-filled or reduced to its
distinct samples, a static net whose pose repeats exactly, truncated, short flights, restamped).
The property: pre-processing finishes with nothing escaping, every file read, and every rejected
demonstration carrying a known reason code, never ``internal_error`` (a contained bug: the
failure names the demonstration's reason so it can be fixed). A failing case prints its draw;
``benchmarks/bench_property_sessions.py --only SEED`` runs it again. The long budget is that
benchmark (``--sessions N --seed S``); here a short one keeps the default suite fast.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import tests.helpers.property_sessions as ps
from mimic.recording.model import BodyTrack
from tests.conftest import REPO, in_ci

#: (seed, kind) of the default suite's draws: the simulator most (its option space is the
#: largest and a session is quick), each mode of the independent generator at least once
DRAWS = [(2900 + i, "sim") for i in range(8)] + [
    (2954, "independent"),
    (2951, "independent"),
    (2952, "paper-csv"),
    (2953, "paper-bag"),
]
#: draws that once broke the property, kept as regression cases (what broke, then the fix)
REGRESSIONS = [
    # a static net reduced to its first and last samples by a distinct-only copy of an
    # independent session: the file was once lost (the roles could not be inferred)
    pytest.param(114, None, id="static-net-distinct-only"),
    # a paper CSV session restamped from 0, forward-filled at 60 Hz, then reduced to its distinct
    # samples: each one-window file was lost when its bodies were written on topics the default
    # config does not name (under 50 samples each, too few for infer_roles); they are written on
    # mocap_optitrack's topics now, as the paper's bag has them
    pytest.param(146, None, id="paper-windows-refilled"),
]
#: draws beyond the short budget (``-m slow``; the benchmark runs as many as asked: the suite
#: keeps to 10 minutes on 2 cores). Left to the benchmark: 3016 (66 s) and 2950, a 38 Hz
#: independent session forward-filled at 60 Hz whose drag fits wander (overflow in the
#: integrator) for ~15 s per analysis (`bench_property_sessions.py --only 2950 3016`).
SLOW_DRAWS = [(3000 + i, None) for i in range(12)]


def _require_generator(kind: str) -> None:
    if kind == "sim" or ps.GENERATOR.exists():
        return
    why = f"independent generator not found at {ps.GENERATOR} (shared/tools beside the clone)"
    if in_ci():
        pytest.fail(why, pytrace=False)
    pytest.skip(why)


def _check(seed: int, kind: str | None, tmp_path: Path) -> ps.Outcome:
    draw = ps.draw_session(seed, kind)
    _require_generator(draw.kind)
    out = ps.run_draw(draw, tmp_path)
    assert not out.failures, draw.describe() + "\n" + "\n".join(out.failures)
    assert out.found > 0 or draw.perturbations, (draw.describe(), "no demonstration found")
    return out


@pytest.mark.parametrize("seed, kind", DRAWS + REGRESSIONS)
def test_drawn_sessions_keep_the_property(seed, kind, tmp_path):
    _check(seed, kind, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("seed, kind", SLOW_DRAWS)
def test_more_drawn_sessions_keep_the_property(seed, kind, tmp_path):
    _check(seed, kind, tmp_path)


def test_the_draws_cover_both_generators_and_every_perturbation():
    """The seeds draw across the space: every generator, perturbation and sim format."""
    draws = [ps.draw_session(s) for s in range(200)]
    assert {d.kind for d in draws} == set(ps.KINDS)
    assert {n for d in draws for n, _ in d.perturbations} == set(ps.PERTURBATIONS)
    sims = [d.options for d in draws if d.kind == "sim"]
    assert {o["format"] for o in sims} == {"ros1", "ros2", "ros2-mcap", "motive-csv", "c3d"}
    rates = [o["camera_rate_hz"] for o in sims if "camera_rate_hz" in o]
    assert min(rates) < 40 and max(rates) > 300
    assert {o.get("family") for o in sims} >= {None, "paper", "arrival", "tumbling"}
    assert ps.draw_session(7).describe() == ps.draw_session(7).describe()  # a seed reproduces


# --- the known codes are the code's -------------------------------------------------------------

_CODE_PATTERNS = (
    r"EventError\(\s*\"(\w+)\"",
    r"TargetError\(\s*\"(\w+)\"",
    r"reject\([^,()]+,\s*\"(\w+)\"",
    r"\bcode = \"(\w+)\"",
)


def test_known_codes_are_every_code_preprocessing_rejects_with():
    """A new reason code in src/mimic/preprocess must join ``KNOWN_CODES`` (and a code no longer
    raised must leave it), so the property checks against the codes the code has."""
    found = set()
    for path in sorted((REPO / "src" / "mimic" / "preprocess").glob("*.py")):
        text = path.read_text(encoding="utf-8")
        for pattern in _CODE_PATTERNS:
            found |= set(re.findall(pattern, text))
    assert "internal_error" in found  # the contained bug's code, which the property forbids
    assert found - {"internal_error"} == ps.KNOWN_CODES


# --- the check can fail ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_session(tmp_path_factory) -> Path:
    from mimic.mocap_sim import simulate_to_file

    path = tmp_path_factory.mktemp("property") / "s.bag"
    simulate_to_file(path, 4, seed=11)
    return path


def test_the_check_reports_an_internal_error_with_its_reason(small_session, monkeypatch):
    import mimic.preprocess.demo_events as demo_events

    def broken(demo, rec):
        raise ZeroDivisionError("planted")

    monkeypatch.setattr(demo_events, "_events_or_reject", broken)
    out = ps.check_preprocessing([small_session])
    assert out.codes == {"internal_error": 4}, out
    assert len(out.failures) == 4
    assert all("internal_error" in f and "ZeroDivisionError: planted" in f for f in out.failures)


def test_the_check_reports_an_unknown_code_and_an_escaped_exception(small_session, monkeypatch):
    import mimic.preprocess.demo_events as demo_events
    from mimic.preprocess.stages import reject

    monkeypatch.setattr(demo_events, "_events_or_reject",
                        lambda demo, rec: reject(demo, "made_up", "planted", rec))  # fmt: skip
    out = ps.check_preprocessing([small_session])
    assert out.failures and all("unknown reason code 'made_up'" in f for f in out.failures)

    def escape(*args, **kwargs):
        raise KeyError("planted")

    monkeypatch.setattr(ps, "preprocess", escape)
    out = ps.check_preprocessing([small_session])
    assert len(out.failures) == 1 and out.failures[0].startswith("exception escaped: KeyError")


def test_the_check_holds_on_a_plain_session(small_session):
    out = ps.check_preprocessing([small_session])
    assert out.failures == [] and out.found == 4 and out.kept == 4, out


# --- the perturbations do what they say --------------------------------------------------------


def _tracks() -> dict[str, BodyTrack]:
    t = 1000.0 + np.arange(0, 3, 1 / 120)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    eff = BodyTrack("tool", t, np.column_stack([np.cos(t), np.sin(t), np.ones_like(t)]), q)
    net = BodyTrack("net", t, np.tile([-0.5, 0.3, 0.4], (len(t), 1)), q, topic="/net")
    net.positions[::2] += 1e-4
    return {"effector": eff, "net": net}


def test_perturbations_do_what_they_say():
    tr = _tracks()
    rot = ps.perturb("rotate", {"deg": 90, "shift_xy": [1.0, 0.0]}, tr, [])
    p = tr["effector"].positions
    np.testing.assert_allclose(rot["effector"].positions, np.column_stack([1 - p[:, 1], p[:, 0],
                               p[:, 2]]), atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.abs(rot["net"].orientations[:, 2]), np.sin(np.pi / 4))
    drop = ps.perturb("drop_stretches", {"n": 3, "body": "net", "max_s": 0.5, "seed": 1}, tr, [])
    assert len(drop["net"].times) < len(tr["net"].times)
    assert len(drop["effector"].times) == len(tr["effector"].times)
    still = ps.perturb("static_net", {}, tr, [])["net"]
    assert len(still.times) == len(tr["net"].times) and np.all(
        still.positions == still.positions[0]
    )
    filled = ps.perturb("forward_fill", {"hz": 100.0}, tr, [])
    assert np.all(np.diff(filled["effector"].times) == pytest.approx(0.01))
    distinct = ps.perturb("distinct_only", {}, ps.perturb("forward_fill", {"hz": 300.0}, tr, []),
                          [])  # fmt: skip
    assert len(distinct["effector"].times) == pytest.approx(len(tr["effector"].times), abs=2)
    cut = ps.perturb("truncate", {"after_release_s": 0.1}, tr, [1001.0])
    assert cut["effector"].times[-1] <= 1001.1
    short = ps.perturb("short_flights", {"visible_s": 0.05, "share": 1.0, "seed": 0},
                       {**tr, "object": tr["effector"]}, [1001.0])["object"]  # fmt: skip
    assert not np.any((short.times > 1001.06) & (short.times < 1002.04))
    moved = ps.perturb("restamp", {"start": 0.0}, tr, [])
    assert moved["effector"].times[0] == 0.0


# --- what the draws found beyond the property ----------------------------------------------------

_PAPER = {"family": "paper", "demos": 6, "seed": 4242, "format": "ros1"}


def _kept(tmp_path: Path, name: str, *perturbations: tuple[str, dict]) -> int:
    draw = ps.SessionDraw(0, "sim", dict(_PAPER), list(perturbations))
    out = ps.run_draw(draw, tmp_path / name)
    assert not out.failures, out.failures
    return out.kept


def test_cut_windows_rotated_about_z_keep_their_throws(tmp_path):
    """Cut windows have no datum: the throw axis is taken from where the windows start toward
    the net (it was -x whatever the net's side: every throw of a rotated session was rejected
    as net_not_passed)."""
    plain = _kept(tmp_path, "plain")
    assert plain >= 4
    for deg in (90, 180, 270):
        assert _kept(tmp_path, f"r{deg}", ("rotate", {"deg": deg, "shift_xy": [0.5, -1.0]})) >= (
            plain - 1
        ), deg


def test_a_static_net_whose_pose_repeats_exactly_keeps_the_throws(tmp_path):
    """A net whose pose never changes, on a forward-filled grid: a static body is static, not a
    fill (``drop_fill_repeats`` keeps its samples); reduced to its first and last samples it was
    off the grid and every throw rejected as net_not_passed."""
    plain = _kept(tmp_path, "plain")
    assert _kept(tmp_path, "still", ("static_net", {})) >= plain - 1
