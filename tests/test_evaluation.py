"""planner.evaluation: suites, option checks, records, summary, determinism, noise labelling, the figure.

Most tests drive the evaluation with a small fake ``solve`` (fast and exact); tests/test_eval_cli.py
runs the real planner end to end.
"""
from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path
from typing import Any

import pytest

from planner import evaluation as ev
from planner.evaluation import EvalConfig, EvalError

RAW = Path(__file__).parent / "data" / "alfred_raw"
PAPER_JSON = Path(ev.__file__).resolve().parent.parent / "sim" / "data" / "alfred" / "paper_table1_tasks.json"


# ---------------------------------------------------------------------------- a fake solve


class FakeEpisode:
    def __init__(self, d: dict[str, Any]) -> None:
        self.d = d

    def to_dict(self) -> dict[str, Any]:
        return self.d


def _h(*parts: Any) -> int:
    return int(hashlib.sha256("|".join(map(str, parts)).encode()).hexdigest()[:8], 16)


def fake_solve(item: Any, *, proposer: Any, faults: Any, setup: str, goal: str, seed: int, **_: Any) -> FakeEpisode:
    """Deterministic in (instruction, setup, seed, noise): the replanner always wins, noise can break it."""
    noisy = getattr(proposer, "label", None) == ev.NOISE_LABEL
    r = _h(item.key, setup, seed, getattr(proposer, "p", 0.0))
    ok = setup == "replanner" or r % 3 == 0
    if noisy and r % 2 == 0:
        ok = False
    met = 2 if ok else r % 2
    return FakeEpisode({
        "task": item.key, "setup": setup, "error": "",
        "goal": None, "planner_goal": {"satisfied": ok, "unmet": [] if ok else ["location"]},
        "checks": {"alfred": {"satisfied": ok, "conditions_met": met, "conditions_total": 2},
                   "state": {"satisfied": ok, "conditions_met": met + 1 if ok else met, "conditions_total": 3}},
        "failures": [{"kind": "not_visible", "iterations": 1, "resolved": setup != "planner", "error": "x"}] * (r % 2),
        "replans": [{"iteration": 1}] * (1 if setup == "replanner" and r % 5 == 0 else 0),
        "rejections": r % 4, "gate_checks": 5, "usage": {"calls": 0, "input_tokens": 0, "output_tokens": 0},
        "timings": {"propose": 0.001 * (r % 7)}, "wall_time": 0.01 * (r % 11), "steps": [], "faults": [],
    })


def cfg(**kw: Any) -> EvalConfig:
    base = dict(suite="paper-table1", setups="planner,resolver,replanner", limit=4)
    base.update(kw)
    return ev.make_config(**base)


# ---------------------------------------------------------------------------- options


def test_unknown_task_type_is_rejected_naming_the_valid_types() -> None:
    with pytest.raises(EvalError, match=r"unknown task type 'bake'.*clean"):
        ev.parse_types("clean,bake")


def test_types_accept_short_and_full_names_and_all() -> None:
    assert ev.parse_types("cool,pick_heat_then_place_in_recep") == ("cool", "heat")
    assert "movable" in ev.parse_types("all")


def test_unknown_setup_is_rejected_and_setups_follow_the_paper_order() -> None:
    with pytest.raises(EvalError, match=r"unknown setup.*'resolve'.*planner, resolver, replanner"):
        ev.parse_setups("planner,resolve")
    assert ev.parse_setups("replanner,planner") == ("planner", "replanner")


def test_the_goal_reader_is_an_option_checked_against_the_registered_readers() -> None:
    assert ev.make_config(reader="offline-open").reader == "offline-open"
    assert ev.make_config().to_dict()["reader"] == "offline"
    with pytest.raises(EvalError, match=r"unknown goal reader 'ofline'.*offline, claude, offline-open"):
        ev.make_config(reader="ofline")


def test_unknown_fault_is_rejected_naming_the_valid_faults() -> None:
    with pytest.raises(EvalError, match=r"unknown fault.*'mud'.*dirty"):
        ev.parse_fault_spec("dirty,mud")
    assert ev.parse_fault_spec("paper") == "paper"
    assert ev.parse_fault_spec("in_closed, dirty") == "in_closed,dirty"


def test_unknown_suite_is_rejected_but_an_existing_path_is_accepted(tmp_path: Path) -> None:
    with pytest.raises(EvalError, match=r"unknown suite 'valid_unseen'.*paper-table1.*json_2.1.0"):
        ev.check_suite("valid_unseen")
    assert ev.check_suite(str(tmp_path)) == str(tmp_path)


def test_noise_levels_parse_sorted_and_out_of_range_is_rejected() -> None:
    assert ev.parse_noise("0.3,0,0.1") == (0.0, 0.1, 0.3)
    with pytest.raises(EvalError, match="outside"):
        ev.parse_noise("1.5")
    with pytest.raises(EvalError, match="not a number"):
        ev.parse_noise("lots")


def test_bad_goal_mode_and_workers_are_rejected() -> None:
    with pytest.raises(EvalError, match="goal mode"):
        ev.make_config(goal="pddl")
    with pytest.raises(EvalError, match="workers"):
        ev.make_config(workers=0)


# ---------------------------------------------------------------------------- suites


def test_paper_suite_is_the_14_tasks_with_their_exact_annotations() -> None:
    items = ev.load_suite(EvalConfig(suite="paper-table1"))
    rows = json.loads(PAPER_JSON.read_text())
    assert len(items) == 14
    assert [(i.task.key, i.repeat_idx, i.paper_task_id) for i in items] == [
        (r["task"], r["repeat_idx"], r["paper_task_id"]) for r in rows]


def test_chc_suite_has_345_instructions_and_types_filter_it() -> None:
    assert len(ev.load_suite(EvalConfig(suite="valid_seen-chc"))) == 345
    cool = ev.load_suite(EvalConfig(suite="valid_seen-chc", types=("cool",)))
    assert cool and all(i.task.task_type == "pick_cool_then_place_in_recep" for i in cool)
    assert len(cool) < 345


def _alfred_split(tmp_path: Path) -> Path:
    """A json_2.1.0/valid_unseen tree, ALFRED's own layout, from the vendored raw trajectories."""
    split = tmp_path / "json_2.1.0" / "valid_unseen"
    for f in sorted(RAW.glob("*traj_data.json")):
        _, task, trial, _ = f.name.split("__")
        d = split / task / trial
        d.mkdir(parents=True)
        shutil.copy(f, d / "traj_data.json")
    return split


def test_path_suite_reads_a_real_alfred_split_directory(tmp_path: Path) -> None:
    split = _alfred_split(tmp_path)
    items = ev.load_suite(ev.make_config(suite=str(split)))
    raw = [json.loads(f.read_text()) for f in RAW.glob("*traj_data.json")]
    assert len(items) == sum(len(r["turk_annotations"]["anns"]) for r in raw)
    assert {i.task.task_type for i in items} == {r["task_type"] for r in raw}
    assert ev.load_suite(ev.make_config(suite=str(split), types="cool"))[0].task.task_type == "pick_cool_then_place_in_recep"


def test_limit_cuts_the_suite_and_jobs_cover_every_setup_and_level() -> None:
    c = cfg(limit=3, noise="0.2")
    jobs = ev.build_jobs(c, ev.load_suite(c))
    assert len(jobs) == 3 * 3 * 2  # 3 instructions x 3 setups x (P=0 baseline, P=0.2)
    assert [j.index for j in jobs] == list(range(len(jobs)))


# ---------------------------------------------------------------------------- results


def test_results_carry_the_documented_schema_keys() -> None:
    res = ev.evaluate(cfg(), fake_solve)
    assert {"schema_version", "config", "summary", "tasks"} <= set(res)
    s = res["summary"]
    for k in ("tasks", "succeeded", "success_rate", "goal_condition_rate", "setups", "ablation", "paper"):
        assert k in s
    for name in ("planner", "resolver", "replanner"):
        for k in ("tasks", "succeeded", "success_rate", "goal_condition_rate", "state_check", "failure_reasons"):
            assert k in s["setups"][name]
    rec = res["tasks"][0]
    for k in ("setup", "key", "task", "annotation", "instruction", "faults", "episode", "paper", "metrics", "noise"):
        assert k in rec
    for k in ("seed", "proposer", "setups", "faults", "goal", "suite", "versions"):
        assert k in res["config"]
    assert len(res["tasks"]) == 4 * 3


def test_summary_rates_are_counted_from_the_episodes() -> None:
    res = ev.evaluate(cfg(), fake_solve)
    for name, agg in res["summary"]["setups"].items():
        recs = [r for r in res["tasks"] if r["setup"] == name]
        ok = sum(r["episode"]["checks"]["alfred"]["satisfied"] for r in recs)
        assert agg["succeeded"] == ok and agg["success_rate"] == ok / len(recs)
        gc = sum(r["episode"]["checks"]["alfred"]["conditions_met"] / 2 for r in recs) / len(recs)
        assert agg["goal_condition_rate"] == pytest.approx(gc)
    assert res["summary"]["success_rate"] == res["summary"]["setups"]["replanner"]["success_rate"] == 1.0


def test_ablation_deltas_are_differences_between_consecutive_setups() -> None:
    s = ev.evaluate(cfg(), fake_solve)["summary"]
    a = s["ablation"]
    assert a[0]["delta_success_rate"] is None
    assert a[2]["delta_success_rate"] == pytest.approx(a[2]["success_rate"] - a[1]["success_rate"])


def test_same_seed_gives_equal_results_modulo_timings() -> None:
    a = ev.without_timings(ev.evaluate(cfg(seed=3), fake_solve))
    b = ev.without_timings(ev.evaluate(cfg(seed=3), fake_solve))
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    c = ev.without_timings(ev.evaluate(cfg(seed=4), fake_solve))
    assert json.dumps(a, sort_keys=True) != json.dumps(c, sort_keys=True)  # the seed really reaches the episodes


def test_two_workers_give_the_same_results_as_one() -> None:
    one = ev.evaluate(cfg(workers=1, noise="0.5"), fake_solve)
    two = ev.evaluate(cfg(workers=2, noise="0.5"), fake_solve)
    assert json.dumps(ev.without_timings(one), sort_keys=True) == json.dumps(ev.without_timings(two), sort_keys=True)


def test_worker_batches_keep_a_trajectorys_annotations_together_and_every_job_once() -> None:
    c = cfg(suite="valid_seen-chc", setups="planner,replanner", limit=30)
    items = ev.load_suite(c)
    jobs = ev.build_jobs(c, items)
    batches = ev._batches(items, jobs)
    assert [j for b in batches for j in b] == jobs  # every job once, in job order
    for b in batches:
        assert len({(items[j.item].task.key, j.setup, j.noise) for j in b}) == 1 and len(b) <= 8
    keys = [(items[b[0].item].task.key, b[0].setup) for b in batches]
    assert all(a != b for a, b in zip(keys, keys[1:]))  # consecutive jobs of one trajectory are never split
    assert len(batches) < len(jobs)  # the suite has trajectories with several annotations


def test_without_timings_drops_only_measured_durations() -> None:
    d = {"wall_time": 1.0, "timings": {"a": 1}, "success": True, "x": [{"wall_time": 2, "k": 1}]}
    assert ev.without_timings(d) == {"success": True, "x": [{"k": 1}]}


# ---------------------------------------------------------------------------- the paper column


def test_paper_numbers_are_read_from_the_task_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sim.alfred.tasks as tasks

    rows = json.loads(PAPER_JSON.read_text())
    rows[0]["paper_no_failure"], rows[0]["paper_success"] = 7, False  # a value no real row has
    alt = tmp_path / "paper.json"
    alt.write_text(json.dumps(rows))
    monkeypatch.setattr(tasks, "PAPER_TASKS", alt)
    res = ev.evaluate(cfg(setups="replanner", limit=2), fake_solve)
    first = res["tasks"][0]["paper"]
    assert first["no_failure"] == 7 and first["success"] is False
    assert "reported" in first["source"]
    assert res["summary"]["paper"]["succeeded"] == 1 and res["summary"]["paper"]["failures"] == 7 + rows[1]["paper_no_failure"]


def test_non_paper_suites_have_no_paper_numbers() -> None:
    res = ev.evaluate(ev.make_config(suite="valid_seen-chc", setups="replanner", limit=2), fake_solve)
    assert res["summary"]["paper"] is None and all(r["paper"] is None for r in res["tasks"])


# ---------------------------------------------------------------------------- noise


def test_noise_results_are_labelled_emulated_proposer_error() -> None:
    res = ev.evaluate(cfg(noise="0.3"), fake_solve)
    noisy = [r for r in res["tasks"] if r["noise"] > 0]
    clean = [r for r in res["tasks"] if r["noise"] == 0]
    assert noisy and all(r["proposer_error"] == "emulated proposer error" for r in noisy)
    assert all(r["proposer_error"] is None for r in clean)
    study = res["summary"]["noise_study"]
    assert study["label"] == "emulated proposer error" and study["levels"] == [0.0, 0.3]
    assert res["config"]["noise_label"] == "emulated proposer error"
    assert "llm result" not in json.dumps(study).lower().replace("not an llm result", "")


def test_noise_wraps_the_proposer_and_the_baseline_does_not() -> None:
    c = cfg(noise="0.2")
    assert ev.make_proposer(c, 0.0).name == "symbolic"
    wrapped = ev.make_proposer(c, 0.2)
    assert wrapped.label == "emulated proposer error" and wrapped.p == 0.2


def test_no_noise_study_without_noise() -> None:
    res = ev.evaluate(cfg(), fake_solve)
    assert res["summary"]["noise_study"] is None and res["config"]["noise_label"] is None


# ---------------------------------------------------------------------------- failure reasons


def test_failure_reasons_are_grouped_by_cause() -> None:
    assert ev.failure_reason({}, None, True) == (None, "")
    assert ev.failure_reason({"error": "proposer: boom"}, None, False)[0] == "proposer error"
    wrong = {"goal": {"object_type": "Mug", "states": ["Clean"], "destination_type": "Shelf"}}
    oracle = {"object_type": "Cup", "states": ["Clean"], "destination_type": "Shelf"}
    assert ev.failure_reason(wrong, oracle, False)[0] == "goal parse: wrong object type"
    unresolved = {"failures": [{"kind": "no_valid_position", "resolved": False, "error": "No valid positions"}]}
    assert ev.failure_reason(unresolved, None, False)[0] == "unresolved execution failure: no_valid_position"
    met = {"planner_goal": {"satisfied": True}}
    assert ev.failure_reason(met, None, False)[0] == "planner's goal met, ALFRED's check not"
    assert ev.failure_reason({"planner_goal": {"unmet": ["x"]}}, None, False) == ("goal unmet at end of plan", "x")


def test_a_crashing_episode_is_recorded_as_failed_not_lost() -> None:
    def boom(item: Any, **_: Any) -> Any:
        raise RuntimeError("emulator exploded")

    res = ev.evaluate(cfg(setups="replanner", limit=2), boom)
    assert [r["failure_reason"] for r in res["tasks"]] == ["episode crashed"] * 2
    assert res["summary"]["succeeded"] == 0



def test_episodes_are_collected_after_every_few_not_during_them_and_the_collection_counts_in_the_episode(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import gc
    import time as time_mod
    import weakref

    class Node:
        pass

    seen: list[tuple[int, ...]] = []
    refs: list[Any] = []
    real_collect = gc.collect

    def slow_collect(*args: Any) -> int:  # a collection that takes a measurable time
        time_mod.sleep(0.05)
        return real_collect(*args)

    def cyclic(item: Any, **kw: Any) -> FakeEpisode:
        seen.append(gc.get_threshold())
        a, b = Node(), Node()
        a.other, b.other = b, a  # a cycle: only the collector frees it
        refs.append(weakref.ref(a))
        return fake_solve(item, **kw)

    monkeypatch.setattr(ev, "EPISODES_PER_COLLECTION", 2)
    monkeypatch.setitem(ev._COLLECTION, "episodes", 0)
    before = gc.get_threshold()
    gc.set_threshold(ev.EPISODE_GC_THRESHOLD, 10, 10)  # an evaluation process's thresholds: nothing collects unseen
    try:
        monkeypatch.setattr(gc, "collect", slow_collect)
        res = ev.evaluate(cfg(setups="replanner", limit=3), cyclic)
        monkeypatch.setattr(gc, "collect", real_collect)
        assert [t[0] for t in seen] == [ev.EPISODE_GC_THRESHOLD] * 3  # no young collection every 700 allocations
        assert gc.get_threshold() == (ev.EPISODE_GC_THRESHOLD, 10, 10)  # the process's own thresholds between episodes
        assert refs[0]() is None and refs[1]() is None  # collected after the second episode
        assert refs[2]() is not None  # the third waits for the fourth
        # the collection is the second episode's time, on top of what the episode itself reported
        extra = [t["episode"]["wall_time"] - 0.01 * (_h(t["key"], "replanner", 0, 0.0) % 11) for t in res["tasks"]]
        assert extra[1] >= 0.05 > max(extra[0], extra[2])
        gc.disable()
        seen.clear()
        ev.evaluate(cfg(setups="replanner", limit=1), cyclic)
        assert not gc.isenabled() and seen == [(ev.EPISODE_GC_THRESHOLD, 10, 10)]  # collection turned off stays off
    finally:
        gc.enable()
        gc.set_threshold(*before)
        real_collect()


# ---------------------------------------------------------------------------- the figure


def test_plot_writes_a_png_with_and_without_noise(tmp_path: Path) -> None:
    plain = ev.plot_results(ev.evaluate(cfg(), fake_solve), tmp_path / "a.png")
    noisy = ev.plot_results(ev.evaluate(cfg(noise="0,0.2"), fake_solve), tmp_path / "b.png")
    for p in (plain, noisy):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    assert Image.open(noisy).size[0] > Image.open(plain).size[0]  # the noise panel is a second axes


@pytest.mark.parametrize("kwargs, message", [
    ({"seed": "x"}, "--seed must be an integer, got 'x'"),
    ({"max_replans": -3}, "--max-replans must be 0 or more"),
    ({"proposer": "gpt"}, "unknown proposer 'gpt': choose one of symbolic"),
])
def test_bad_api_options_are_refused_naming_the_option(kwargs: dict, message: str) -> None:
    from planner.evaluation import EvalError, make_config

    with pytest.raises(EvalError, match=re.escape(message)):
        make_config(**kwargs)


def test_the_collection_after_an_episode_counts_in_its_wall_time(monkeypatch) -> None:
    """Deferring the collector must not hide its cost: the episode's wall time includes it."""
    import time

    monkeypatch.setattr(ev, "EPISODES_PER_COLLECTION", 1)  # a collection after every episode
    monkeypatch.setattr(ev.gc, "collect", lambda *a: 0)  # a collection that takes no time: the episode's own wall time
    plain = ev.evaluate(cfg(setups="replanner", limit=2), fake_solve)

    def slow_collect(*a: Any) -> int:
        time.sleep(0.05)
        return 0

    monkeypatch.setattr(ev.gc, "collect", slow_collect)
    slow = ev.evaluate(cfg(setups="replanner", limit=2), fake_solve)
    for a, b in zip(plain["tasks"], slow["tasks"]):
        assert b["episode"]["wall_time"] >= a["episode"]["wall_time"] + 0.045  # the 50 ms collection, less timer jitter
        assert b["metrics"]["wall_time"] == b["episode"]["wall_time"]
