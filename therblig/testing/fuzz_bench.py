"""Fuzz every loader and the command line for minutes (issue 14): cases, crashes, per target.

Plays the cases of :mod:`therblig.testing.fuzz` (the ones ``tests/test_fuzz.py`` plays a few of)
in a loop until --minutes have passed, round robin over the targets: for each loader (IMU
model, hand CNN, skin GMM, glove library, demonstration, run log, program XML, protocol, the
sequence recognisers' model files of every kind) a valid file
damaged (1-3 flipped bits, a cut, inserted bytes) or, checksums kept right, an arbitrary JSON
value in one metadata field; and argv for ``therblig.cli.main`` with the commands' work stubbed
out.  First, for each sealed model file, exactly --flips single-bit flips at random positions
(the "30 random single-bit flips" of issue 14, defect 3): every one must be refused.

A crash is anything but the loader's documented error (or, for the command line, an exit
code other than 0, 1, 2 or a traceback).  Goal: 0 crashes, 0 damaged sealed files accepted.

(This benchmark lives beside its cases in ``therblig/testing`` rather than in ``benchmarks/``:
it drives ``therblig.cli``, which ``benchmarks/`` may not import.)

Examples:
  therblig bench fuzz --minutes 1
  therblig bench fuzz --minutes 10 --seed 3 --json
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from common.checks import nonnegative_int, positive_float, positive_int
from common.files import to_json


def _minutes(text) -> float:
    value = positive_float(text)
    if value > 24 * 60:
        raise argparse.ArgumentTypeError(f"{text!r} minutes is more than a day")
    return value


def add_arguments(parser) -> None:
    parser.add_argument("--minutes", type=_minutes, default=1.0, help="how long to fuzz (default 1)")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the cases (default 0)")
    parser.add_argument("--flips", type=positive_int, default=30,
                        help="single-bit flips of each sealed model file, all of which must be refused (default 30)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


_JSON_VALUES = (None, True, False, 0, -1, 1.5, 1e308, -1e308, 2**70, "", "five", "abc", [], {}, [1, 2], {"a": None},
                [[[[[]]]]], "nan", "inf", [0.5] * 50)


def _random_json(rng, depth=0):
    r = rng.uniform()
    if depth < 3 and r < 0.15:
        return [_random_json(rng, depth + 1) for _ in range(int(rng.integers(0, 4)))]
    if depth < 3 and r < 0.25:
        return {str(rng.integers(100)): _random_json(rng, depth + 1) for _ in range(int(rng.integers(0, 3)))}
    if r < 0.45:
        return float(rng.normal() * 10.0 ** rng.integers(-5, 300))
    return _JSON_VALUES[int(rng.integers(len(_JSON_VALUES)))]


def _damage(data: bytes, rng) -> tuple[bytes, str]:
    from therblig.testing import fuzz

    how = int(rng.integers(3))
    if how == 0:
        bits = rng.integers(0, 8 * len(data), int(rng.integers(1, 4)))
        return fuzz.flip_bits(data, bits), "flip"
    if how == 1:
        return fuzz.cut(data, int(rng.integers(len(data)))), "cut"
    payload = rng.integers(0, 256, int(rng.integers(1, 17)), dtype=np.uint8).tobytes()
    return fuzz.splice(data, int(rng.integers(len(data) + 1)), payload, int(rng.integers(0, 9))), "splice"


def _argv(rng, words) -> list[str]:
    from therblig.testing import fuzz

    argv = []
    for _ in range(int(rng.integers(1, 7))):
        r = rng.uniform()
        if r < 0.55:
            argv.append(words[int(rng.integers(len(words)))])
        elif r < 0.9:
            argv.append(fuzz.HOSTILE_VALUES[int(rng.integers(len(fuzz.HOSTILE_VALUES)))])
        else:
            argv.append("".join(chr(int(c)) for c in rng.integers(32, 0x2FF, int(rng.integers(0, 8)))))
    return argv


def run(minutes: float, seed: int = 0, flips: int = 30, log=lambda m: None) -> dict:
    from therblig.testing import fuzz

    rng = np.random.default_rng(seed)
    folder = Path(tempfile.mkdtemp(prefix="therblig-bench-fuzz-"))
    valid = {}
    for name in fuzz.LOADER_NAMES:
        loader = fuzz.loaders()[name]
        (folder / name).mkdir()
        path = loader.make(folder / name)
        valid[name] = (loader, path, path.read_bytes())
    stats = defaultdict(lambda: {"cases": 0, "loaded": 0, "refused": 0, "accepted": 0, "crashes": 0,
                                 "accepted_damage": 0, "examples": []})

    def record(target, outcome, detail, damaged_sealed=False):
        s = stats[target]
        s["cases"] += 1
        s["crashes" if outcome == "crash" else outcome] += 1
        if outcome == "crash" and len(s["examples"]) < 5:
            s["examples"].append(detail)
        if damaged_sealed and outcome == "loaded":
            s["accepted_damage"] += 1

    bit_flips = {}
    for name, (loader, path, data) in valid.items():
        if not loader.sealed:
            continue
        refused = 0
        for bit in rng.integers(0, 8 * len(data), flips):
            case = folder / name / "flip.bin"
            case.write_bytes(fuzz.flip_bits(data, [bit]))
            outcome, detail = fuzz.run_case(loader, case)
            record(name, outcome, detail, damaged_sealed=True)
            refused += outcome == "refused"
        bit_flips[name] = {"flips": flips, "refused": refused}
        log(f"{name}: {refused} of {flips} single-bit flips refused")

    words = fuzz.argv_words()
    deadline = time.monotonic() + minutes * 60.0
    targets = list(valid) + ["cli"]
    k = 0
    while time.monotonic() < deadline:
        target = targets[k % len(targets)]
        k += 1
        if target == "cli":
            outcome, detail = fuzz.run_argv(_argv(rng, words))
            record("cli", outcome, detail)
            continue
        loader, path, data = valid[target]
        if loader.meta is not None and rng.uniform() < 0.5:
            meta = loader.meta(path)
            fields = fuzz.meta_fields(meta)
            field = fields[int(rng.integers(len(fields)))]
            try:
                case = loader.rewrite(path, fuzz.with_field(meta, field, _random_json(rng)), folder / target / "meta.bin")
            except Exception:  # noqa: BLE001 - the writer refused the value: no case
                stats[target].setdefault("unwritable", 0)
                stats[target]["unwritable"] += 1
                continue
            outcome, detail = fuzz.run_case(loader, case)
            record(target, outcome, f"{field}: {detail}")
        else:
            changed, how = _damage(data, rng)
            case = folder / target / "damaged.bin"
            case.write_bytes(changed)
            outcome, detail = fuzz.run_case(loader, case)
            record(target, outcome, f"{how}: {detail}", damaged_sealed=loader.sealed and changed != data)
    per = {t: dict(stats[t]) for t in targets}
    return {"minutes": minutes, "seed": seed, "cases": sum(s["cases"] for s in per.values()),
            "crashes": sum(s["crashes"] for s in per.values()),
            "accepted_damage": sum(s["accepted_damage"] for s in per.values()),
            "bit_flips": bit_flips, "targets": per}


def _table(r: dict) -> str:
    lines = [f"{'target':15} {'cases':>6} {'loaded':>7} {'refused':>8} {'accepted':>9} {'crashes':>8} {'damage ok':>10}",
             "-" * 70]
    for name, s in r["targets"].items():
        lines.append(f"{name:15} {s['cases']:6d} {s['loaded']:7d} {s['refused']:8d} {s['accepted']:9d} "
                     f"{s['crashes']:8d} {s['accepted_damage']:10d}")
        for ex in s["examples"]:
            lines.append(f"    crash: {ex}")
    flips = ", ".join(f"{k} {v['refused']}/{v['flips']}" for k, v in r["bit_flips"].items())
    lines.append(f"single-bit flips refused: {flips}")
    lines.append(f"cases {r['cases']}, crashes {r['crashes']}, damaged sealed files accepted {r['accepted_damage']}")
    return "\n".join(lines)


def main(args) -> int:
    wall = time.perf_counter()
    r = run(args.minutes, args.seed, args.flips, log=lambda m: print(m, file=sys.stderr, flush=True))
    r["wall_s"] = time.perf_counter() - wall
    if args.json:
        print(to_json(r))
    else:
        print(_table(r))
        print(f"wall time {r['wall_s']:.1f} s")
    return 0
