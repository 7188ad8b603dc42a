"""Hand-image recognition (seed 004 §5.1–§5.4): skin models, CNN against baselines, demonstrations.

What it measures, on rendered data whose difficulty is fixed in scenes/hand/difficulty.py:

1. skin segmentation (Tables 2–3): the fixed YCbCr threshold of eq. (1) against the GMM,
   pixel precision / recall / F1 and the rate of images whose hand is segmented usably
   (IoU >= 0.7 with the true hand), under light on and light off.  The GMM is the system's
   calibration: trained on a separate 15-cell session (§3.1.2) of every user, including the
   held-out ones; "gmm_unseen_users" is a GMM whose session lacked the test users (a new
   user who skipped calibration: an unseen skin tone is the failure it shows);
   "gmm_unseen_users_adapted" is that GMM extended with each test user's own 15-cell session
   (a separate rendering, never the test images): what the demonstrations below do;
2. hand shapes (Tables 4–9): four-fold cross-validation over 8 simulated subjects (each fold
   holds out 2 whole subjects: sizes and skin tones never seen in training), the CNN of
   §3.2.1 (``--epochs`` 200, its scores averaged over the crop and two zoomed views of it;
   ``--members`` > 1 averages several such CNNs) against Eigenface (9 eigen-images + nearest
   neighbour) and Fourier descriptors;
   per-class accuracy; an image whose hand cannot be segmented counts as an error; the
   crops come from the calibrated GMM;
3. time per image (Table 9): CNN inference in batches of 256 on one thread (all its views and
   members, as the recogniser runs it), the baselines' classification, and the skin +
   calibration front end;
4. hand size (Tables 10–11): trained on the 4 middle-sized subjects, tested on the 2
   smallest and 2 largest; then with a first session of those subjects added to training
   and tested on a second session;
5. end to end: ``--demos`` random demonstrations (random order, a new random subject, light
   switched at random), recognised and planned by the recogniser trained on all 8 subjects;
   each new subject first does their own 15-cell skin session, which extends the GMM for
   their demonstration (as ``therblig demo cube-stacking`` does);
   success when the program's stack is the demonstrated one and the UR3, running the compiled
   program in the cube-stacking world, builds that stack (``--no-robot`` skips the robot).

Diagnostics: per-subject accuracy (with each subject's hand size and skin tone) and the
CNN's largest confusions are printed beside the per-class table.  ``--seeds A:B`` runs part 2
alone on every dataset seed A..B-1 and prints one row a seed (CNN, Eigenface, Fourier, the
folds, the worst subject, the weakest shape, the CNN's time per image, its top confusions);
``--only demos`` runs part 5 alone with a trained model file (by default the shipped models,
which are this benchmark's seed-0 demonstration recogniser), reporting every refusal's reason
and whether a program was wrong (recognised, but not the demonstrated stack).

examples:
  therblig bench hand-images                      (about 15 minutes on this 2-core machine)
  therblig bench hand-images --seeds 0:5 --workers 2
      (held-out CNN / Eigenface / Fourier on dataset seeds 0-4, one table; about 6 minutes of CPU a seed)
  therblig bench hand-images --only demos --demos 40 --seed 7
      (40 demonstrations of stream 7 end to end with the shipped models; --no-robot judges the programs only)
  therblig bench hand-images --json --out artefacts/hand-images
  therblig bench hand-images --per-class 100 --save-models gestures/hand_images/models/hand_images.npz
      (this is how the shipped models were made; `therblig models rebuild --only hand-images` trains
      the same models without the evaluation)
  therblig bench hand-images --per-class 20 --demos 3 --epochs 5   (a quick smoke run)
  therblig bench hand-images --workers 2   (the four folds as Ray tasks; time per image is then
      measured while another fold trains)
"""

from __future__ import annotations

from common.checks import nonempty, writable_out_dir

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from common.files import atomic_output, atomic_write, to_json, write_json
from gestures.hand_images.baselines import EigenfaceClassifier, FourierDescriptorClassifier
from gestures.hand_images.classes import HAND_SHAPES
from gestures.hand_images.cnn import CNNClassifier
from gestures.hand_images.recogniser import HandImageRecogniser
from gestures.hand_images.skin import ThresholdSkin

N_SUBJECTS = 8
FOLDS = [(0, 4), (1, 5), (2, 6), (3, 7)]      # test subjects of each fold (sizes spread)
MIDDLE, EXTREME = (2, 3, 4, 5), (0, 1, 6, 7)
MIN_PER_CLASS = 5                             # fewer leaves a fold without a usable class
SKIN_MODELS = ("threshold", "gmm", "gmm_unseen_users", "gmm_unseen_users_adapted")


def log(msg: str) -> None:
    print(f"[hand-images] {msg}", file=sys.stderr, flush=True)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=0, help="seed of subjects, images and demonstrations (default 0)")
    parser.add_argument("--per-class", type=int, default=100,
                        help="images per subject and hand shape (default 100: 600 train / 200 test a class a fold)")
    parser.add_argument("--epochs", type=int, default=200,
                        help="CNN training epochs (default 200; chosen on development dataset seeds 5 and 7, see "
                        "gestures/hand_images/README.md)")
    parser.add_argument("--members", type=int, default=1,
                        help="CNNs of the §3.2.1 architecture whose O8 scores are averaged (default 1: on "
                        "development subjects two 60-epoch members gained less than one of 120 epochs)")
    parser.add_argument("--demos", type=int, default=20, help="random demonstrations end to end (default 20)")
    parser.add_argument("--no-robot", dest="robot", action="store_false",
                        help="judge the demonstrations by the recognised program only, without running "
                        "each program on the UR3 (default: run it and check the robot's stack)")
    parser.add_argument("--save-models", metavar="FILE", type=nonempty,
                        help="save the skin GMM and CNN trained on all subjects (one model file, .npz)")
    parser.add_argument("--seeds", metavar="A:B", type=seed_range,
                        help="held-out shape accuracy (part 2 only) on every dataset seed A, A+1, ..., B-1, "
                        "one row each in one table (e.g. 0:5); --seed is then ignored")
    parser.add_argument("--only", choices=("demos",),
                        help="demos: part 5 alone, --demos demonstrations of --seed's stream recognised by the "
                        "shipped models (the seed-0 demonstration recogniser, or --models FILE), no training")
    parser.add_argument("--models", metavar="FILE", type=nonempty,
                        help="with --only demos: the hand-image model file (default: the shipped models)")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    parser.add_argument("--out", metavar="DIR", type=writable_out_dir, help="write report.json, report.md and plots")
    from sweeps import options

    options.add_arguments(parser, unit="of the four folds")


# -- measurements ----------------------------------------------------------------------------
def skin_scores(model, rgbs, masks, lights) -> dict:
    out = {}
    for li, light in enumerate(("on", "off")):
        sel = np.flatnonzero(lights == li)
        tp = fp = fn = 0
        usable = 0
        for i in sel:
            pred = model.predict_mask(rgbs[i])
            gt = masks[i]
            tp += int((pred & gt).sum())
            fp += int((pred & ~gt).sum())
            fn += int((~pred & gt).sum())
            usable += _hand_iou(pred, gt) >= 0.7
        prec, rec = tp / max(tp + fp, 1), tp / max(tp + fn, 1)
        out[light] = dict(precision=prec, recall=rec, f1=2 * prec * rec / max(prec + rec, 1e-9),
                          usable_hand_rate=usable / max(len(sel), 1), images=int(len(sel)))
    return out


def _hand_iou(pred, gt) -> float:
    from gestures.errors import GestureError
    from gestures.hand_images.calibration import hand_blob

    try:
        blob = hand_blob(pred)
    except GestureError:
        return 0.0
    return float((blob & gt).sum() / max((blob | gt).sum(), 1))


def adapted_skin_scores(gmm, subjects, test_subjects, data, seed) -> dict:
    """The GMM that never saw the test users, adapted to each one's own 15-cell session (the
    demonstrations' procedure for a new teacher), scored on that user's images."""
    from gestures.hand_images.recogniser import TEACHER_WEIGHT, adapted_to_session
    from scenes.hand.dataset import skin_session

    rows = []
    for s in test_subjects:
        sel = data["subject"] == s
        model = adapted_to_session(gmm, skin_session(subjects[s], seed=seed + 1000 * (s + 1)), TEACHER_WEIGHT)
        rows.append(skin_scores(model, data["rgb"][sel], data["mask"][sel], data["light"][sel]))
    return {light: {k: float(np.mean([r[light][k] for r in rows])) for k in rows[0][light]}
            for light in ("on", "off")}


def per_class(y_true, y_pred) -> list[float]:
    return [float((y_pred[y_true == k] == k).mean()) if (y_true == k).any() else float("nan")
            for k in range(len(HAND_SHAPES))]


def seed_range(text: str) -> range:
    """``A:B`` -> range(A, B): dataset seeds A to B-1 (B exclusive, as Python slices)."""
    try:
        a, b = (int(x) for x in str(text).split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give seeds as A:B, e.g. 0:5 for seeds 0 to 4") from None
    if a < 0 or b <= a:
        raise argparse.ArgumentTypeError(f"{text!r}: give seeds as A:B with 0 <= A < B (seeds A to B-1)")
    return range(a, b)


def per_subject(subjects, subj, y_true, y_pred) -> list[dict]:
    """Each subject's held-out accuracy with what makes the subject: hand size and skin tone."""
    return [dict(name=s.name, scale=round(s.scale, 3), skin_rgb=[round(c, 3) for c in s.skin_rgb],
                 accuracy=float((y_pred[subj == i] == y_true[subj == i]).mean()) if (subj == i).any() else float("nan"))
            for i, s in enumerate(subjects)]


def top_confusions(confusion, k: int = 5) -> list[tuple[str, str, int]]:
    """The ``k`` largest off-diagonal cells (true, predicted, count) of a confusion matrix whose
    first row and column are "no usable hand"."""
    labels = ["no hand"] + list(HAND_SHAPES)
    cm = np.asarray(confusion)
    cells = [(int(cm[i, j]), labels[i], labels[j]) for i in range(len(cm)) for j in range(len(cm))
             if i != j and cm[i, j] > 0]
    return [(t, p, n) for n, t, p in sorted(cells, reverse=True)[:k]]


def make_cnn(args, seed: int) -> CNNClassifier:
    """The CNN every split trains: ``--members`` networks of §3.2.1, ``--epochs`` each."""
    return CNNClassifier(epochs=args.epochs, n_members=args.members, random_state=seed)


def evaluate_split(train, test, args, seed):
    """Fit CNN, Eigenface, Fourier on ``train`` crops, score on ``test`` (failures count as errors)."""
    gtr, mtr, oktr, ytr = train
    gte, mte, okte, yte = test
    cnn = make_cnn(args, seed).fit(gtr[oktr], ytr[oktr])
    eig = EigenfaceClassifier().fit(gtr[oktr], ytr[oktr])
    fd = FourierDescriptorClassifier().fit(mtr[oktr], ytr[oktr])
    preds = {}
    for name, model, X in (("cnn", cnn, gte), ("eigenface", eig, gte), ("fourier", fd, mte)):
        p = np.full(len(yte), -1)
        p[okte] = model.predict(X[okte])
        preds[name] = p
    return preds, (cnn, eig, fd)


def time_per_image(models, gte, mte, okte) -> dict:
    import torch

    cnn, eig, fd = models
    torch.set_num_threads(1)
    X = np.concatenate([gte[okte]] * max(1, 2048 // max(okte.sum(), 1)))[:2048]
    cnn.predict_proba(X[:256], batch_size=256)
    best = np.inf
    for _ in range(5):
        t = time.perf_counter()
        cnn.predict_proba(X, batch_size=256)
        best = min(best, time.perf_counter() - t)
    out = {"cnn": 1000 * best / len(X)}
    Xe, Me = gte[okte][:400], mte[okte][:400]
    t = time.perf_counter()
    eig.predict(Xe)
    out["eigenface"] = 1000 * (time.perf_counter() - t) / len(Xe)
    t = time.perf_counter()
    fd.predict(Me)
    out["fourier"] = 1000 * (time.perf_counter() - t) / len(Me)
    return out


def run_demos(recogniser, n: int, seed: int, robot: bool) -> dict:
    from planners.demonstration import DemonstrationError, DemonstrationPlanner, to_program
    from planners.therbligs import stack_order_from_therbligs
    from scenes.hand.demonstrator import render_demonstration

    rng = np.random.default_rng(seed + 7919)
    rows = []
    for k in range(n):
        order = [str(c) for c in rng.permutation(["green", "red", "blue"])]
        demo_seed = int(rng.integers(1 << 30))
        t0 = time.perf_counter()
        demo = render_demonstration(order, seed=demo_seed)
        t1 = time.perf_counter()
        obs = recogniser.observe(demo)
        truth = demo.metadata["truth"]["shapes"]
        names = obs.shape_names()
        row = dict(order=order, seed=demo_seed, frames=len(demo),
                   subject_scale=round(demo.metadata["generator"]["subject"]["scale"], 3),
                   lights=[x[1] for x in demo.metadata["generator"]["light_schedule"]],
                   frame_shape_accuracy=float(np.mean([a == b for a, b in zip(names, truth)])),
                   undetermined_fraction=float(np.mean([a == "undetermined" for a in names])),
                   render_s=round(t1 - t0, 2), recognise_s=round(time.perf_counter() - t1, 2))
        try:
            reading = DemonstrationPlanner().read(obs)
            program = to_program(reading)
            row["recognised_order"] = stack_order_from_therbligs(program)
            row["success"] = row["recognised_order"] == order
        except DemonstrationError as exc:
            row.update(recognised_order=None, success=False, refused=exc.problems[:3])
            program = None
        if robot and row["success"]:
            row["robot"] = _run_on_robot(program, order, demo_seed)
            row["success"] = bool(row["robot"]["success"])
        row["outcome"] = ("reproduced" if row["success"] else "refused" if row["recognised_order"] is None
                          else "wrong program" if row["recognised_order"] != order else "robot failed")
        rows.append(row)
        log(f"demo {k + 1}/{n}: {','.join(order)} seed {demo_seed} -> {row['recognised_order']} "
            f"({'ok' if row['success'] else 'FAILED'}; frame shapes {row['frame_shape_accuracy']:.2f})"
            + (f"; refused: {row['refused'][0]}" if row.get("refused") else ""))
    return dict(rows=rows, success_rate=float(np.mean([r["success"] for r in rows])) if rows else float("nan"),
                successes=int(sum(r["success"] for r in rows)),
                outcomes={k: sum(r["outcome"] == k for r in rows)
                          for k in ("reproduced", "refused", "wrong program", "robot failed")})


def _run_on_robot(program, order, seed) -> dict:
    from planners.compile import compile as compile_program
    from scenes.runner import run_scenario
    from scenes.scenarios.cube_stacking import CubeStacking
    from scenes.worlds.cube_stacking import COLOURS

    root = compile_program(program, known_objects=list(COLOURS))
    result = run_scenario(CubeStacking(order, root, seed=seed % 1000)).result
    return dict(success=bool(result.success), observed_order=list(result.observed_order),
                sim_time_s=result.sim_time_s, wall_time_s=result.wall_time_s)


def run_fold(f: int, test_subjects, subjects, data, grey, masks, ok, gmm_all, settings, seed: int,
             verbose: bool = True, with_skin: bool = True) -> dict:
    """Fold ``f`` (a unit): skin scores of its test subjects (unless ``with_skin`` is False) and the
    three shape classifiers trained on the other subjects; the first fold also times the
    classifiers and the front end."""
    say = log if verbose else (lambda msg: None)
    y, subj = data["label"], data["subject"]
    te = np.isin(subj, test_subjects)
    skin = fold_skin_scores(f, test_subjects, subjects, data, gmm_all, seed, say) if with_skin else None
    say(f"fold {f + 1}/4: training CNN, Eigenface, Fourier on {int(ok[~te].sum())} crops")
    return _fold_shapes(f, te, data, grey, masks, ok, gmm_all, settings, seed, say, skin)


def fold_skin_scores(f, test_subjects, subjects, data, gmm_all, seed, say) -> dict:
    from scenes.hand.training import train_skin_model

    tr_sub = [s for i, s in enumerate(subjects) if i not in test_subjects]
    te = np.isin(data["subject"], test_subjects)
    say(f"fold {f + 1}/4: skin scores (threshold, GMM, GMM without the test users' session, "
        "and that GMM adapted to each test user's own session)")
    gmm_ho = train_skin_model(tr_sub, seed=seed + 10 * f)
    rgb_te, mask_te, light_te = data["rgb"][te], data["mask"][te], data["light"][te]
    skin = dict(gmm=skin_scores(gmm_all, rgb_te, mask_te, light_te),
                gmm_unseen_users=skin_scores(gmm_ho, rgb_te, mask_te, light_te),
                gmm_unseen_users_adapted=adapted_skin_scores(gmm_ho, subjects, test_subjects, data, seed + 10 * f),
                threshold=skin_scores(ThresholdSkin(), rgb_te, mask_te, light_te))
    return skin


def _fold_shapes(f, te, data, grey, masks, ok, gmm_all, settings, seed, say, skin) -> dict:
    y = data["label"]
    preds, models = evaluate_split((grey[~te], masks[~te], ok[~te], y[~te]),
                                   (grey[te], masks[te], ok[te], y[te]), settings, seed + f)
    accuracy = {k: float((p == y[te]).mean()) for k, p in preds.items()}
    timing = None
    if f == 0:
        timing = time_per_image(models, grey[te], masks[te], ok[te])
        t = time.perf_counter()
        for rgb in data["rgb"][:200]:
            try:
                HandImageRecogniser.from_stages(gmm_all, models[0]).calibrate(rgb, _mpp())
            except Exception:  # noqa: BLE001 - timing the front end only
                pass
        timing["skin_and_calibration"] = 1000 * (time.perf_counter() - t) / 200
    say(f"fold {f + 1}/4: " + ", ".join(f"{k} {v:.3f}" for k, v in accuracy.items()))
    return dict(skin=skin, preds=preds, accuracy=accuracy, timing=timing)


# -- the benchmark ---------------------------------------------------------------------------
def shape_folds(args, seed: int, with_skin: bool = True) -> dict:
    """Parts 1-3 on dataset ``seed``: render, the calibrated GMM's crops, the four folds (here or
    as Ray tasks), every image's held-out prediction by each classifier."""
    from sweeps.executor import Unit, run_units

    from scenes.hand.dataset import make_subjects, render_dataset
    from scenes.hand.training import calibrate_images, train_skin_model

    subjects = make_subjects(N_SUBJECTS, seed=seed)
    log(f"seed {seed}: rendering {args.per_class} images x 7 shapes x {N_SUBJECTS} subjects")
    data = render_dataset(subjects, args.per_class, seed=seed + 1)
    y, subj = data["label"], data["subject"]

    # The skin model is the system's calibration (§3.1.2): every user first holds an open hand
    # over the 15 cells.  That session (its own rendered images) of all 8 subjects trains the
    # GMM the recognisers use; the shape images of the held-out subjects are never used for
    # training.  The skin table also shows a GMM that did not see the test users' session.
    log("skin GMM from the 15-cell calibration session of all subjects")
    gmm_all = train_skin_model(subjects, seed=seed + 99)
    grey, masks, ok = calibrate_images(gmm_all, data["rgb"])
    folds, skin_rows = [], []
    preds_all = {k: np.full(len(y), -1) for k in ("cnn", "eigenface", "fourier")}
    timing = None
    parallel = getattr(args, "workers", None) is not None or getattr(args, "address", None) is not None
    settings = argparse.Namespace(epochs=args.epochs, members=args.members)
    # one unit per fold (skin scores, then CNN / Eigenface / Fourier trained and scored), here or
    # as Ray tasks; the images are shared by the folds (in Ray's object store once)
    units = [Unit(f, run_fold, (f, test_subjects, subjects, data, grey, masks, ok, gmm_all, settings,
                                seed, not parallel, with_skin))
             for f, test_subjects in enumerate(FOLDS)]

    def done(k: int, outcome) -> None:
        if parallel and outcome.ok:
            log(f"fold {k + 1}/4: " + ", ".join(f"{n} {v:.3f}" for n, v in outcome.value["accuracy"].items()))

    from sweeps import options

    outcomes = run_units(units, listener=options.listener(args, "bench hand-images", None, done),
                         **options.execution(args))
    broken = [f"fold {o.key + 1}: {o.error}" for o in outcomes if not o.ok]
    if broken:
        raise RuntimeError("hand-image folds failed on both attempts: " + "; ".join(broken))
    for test_subjects, outcome in zip(FOLDS, outcomes):
        fold = outcome.value
        te = np.isin(subj, test_subjects)
        skin_rows.append(fold["skin"])
        for k, p in fold["preds"].items():
            preds_all[k][te] = p
        folds.append(fold["accuracy"])
        timing = timing or fold["timing"]
    from sklearn.metrics import confusion_matrix

    acc = {k: float(np.mean([f[k] for f in folds])) for k in ("cnn", "eigenface", "fourier")}
    confusion = confusion_matrix(y, preds_all["cnn"], labels=list(range(-1, 7))).tolist()
    return dict(subjects=subjects, data=data, grey=grey, masks=masks, ok=ok, gmm_all=gmm_all,
                folds=folds, skin_rows=skin_rows, preds_all=preds_all, timing=timing, accuracy=acc,
                confusion=confusion,
                per_subject={k: per_subject(subjects, subj, y, p) for k, p in preds_all.items()},
                per_class={k: dict(zip(HAND_SHAPES, per_class(y, p))) for k, p in preds_all.items()})


def run(args) -> dict:
    from scenes.hand.dataset import render_dataset
    from scenes.hand.training import calibrate_images

    t_start = time.perf_counter()
    part = shape_folds(args, args.seed)
    subjects, data, grey, masks, ok, gmm_all = (part[k] for k in ("subjects", "data", "grey", "masks", "ok", "gmm_all"))
    y, subj = data["label"], data["subject"]
    skin_rows, preds_all, folds, timing = part["skin_rows"], part["preds_all"], part["folds"], part["timing"]

    # hand size (Tables 10-11)
    log("hand size: training on the middle sizes, testing on the smallest and largest")
    mid, ext = np.isin(subj, MIDDLE), np.isin(subj, EXTREME)
    size_untrained, _ = evaluate_split((grey[mid], masks[mid], ok[mid], y[mid]),
                                       (grey[ext], masks[ext], ok[ext], y[ext]), args, args.seed + 50)
    # the paper's fixed crop (no size normalisation), same split
    gfix, mfix, okfix = calibrate_images(gmm_all, data["rgb"], size_normalise=None)
    fixed_untrained, _ = evaluate_split((gfix[mid], mfix[mid], okfix[mid], y[mid]),
                                        (gfix[ext], mfix[ext], okfix[ext], y[ext]), args, args.seed + 50)
    second = render_dataset([subjects[i] for i in EXTREME], max(10, args.per_class // 2), seed=args.seed + 2)
    g2, m2, ok2 = calibrate_images(gmm_all, second["rgb"])
    train_idx = mid | ext
    size_trained, _ = evaluate_split((grey[train_idx], masks[train_idx], ok[train_idx], y[train_idx]),
                                     (g2, m2, ok2, second["label"]), args, args.seed + 51)
    size = dict(
        untrained=dict(cnn=float((size_untrained["cnn"] == y[ext]).mean()),
                       per_class=per_class(y[ext], size_untrained["cnn"]),
                       by_subject={subjects[i].name + f" (x{subjects[i].scale:.2f})":
                                   float((size_untrained["cnn"][subj[ext] == i] == y[ext][subj[ext] == i]).mean())
                                   for i in EXTREME}),
        trained=dict(cnn=float((size_trained["cnn"] == second["label"]).mean()),
                     per_class=per_class(second["label"], size_trained["cnn"])),
        untrained_fixed_crop=dict(cnn=float((fixed_untrained["cnn"] == y[ext]).mean()),
                                  per_class=per_class(y[ext], fixed_untrained["cnn"])))

    # the recogniser of the demonstrations: trained on all subjects
    log("training the demonstration recogniser on all 8 subjects")
    cnn_all = make_cnn(args, args.seed).fit(grey[ok], y[ok])
    recogniser = HandImageRecogniser.from_stages(gmm_all, cnn_all)
    if args.save_models:
        path = recogniser.save(args.save_models, note=f"therblig bench hand-images --seed {args.seed} "
                               f"--per-class {args.per_class} --epochs {args.epochs} --members {args.members}")
        log(f"saved the models: {path}")
    log(f"{args.demos} random demonstrations end to end" + (" (with the UR3)" if args.robot else ""))
    demos = run_demos(recogniser, args.demos, args.seed, args.robot)

    skin = {m: {light: {k: float(np.mean([r[m][light][k] for r in skin_rows]))
                        for k in ("precision", "recall", "f1", "usable_hand_rate")}
                for light in ("on", "off")} for m in SKIN_MODELS}
    acc = part["accuracy"]
    return dict(
        benchmark="hand-images", seed=args.seed, per_class_images=args.per_class, subjects=N_SUBJECTS,
        subject_sizes=[round(s.scale, 3) for s in subjects], epochs=args.epochs, cnn_members=args.members,
        cnn_accuracy=acc["cnn"], eigenface_accuracy=acc["eigenface"], fourier_accuracy=acc["fourier"],
        fold_accuracy=folds,
        per_class=part["per_class"], per_subject=part["per_subject"],
        cnn_confusion=part["confusion"], cnn_top_confusions=top_confusions(part["confusion"]),
        cnn_ms_per_image=timing["cnn"], eigenface_ms_per_image=timing["eigenface"],
        fourier_ms_per_image=timing["fourier"], front_end_ms_per_image=timing["skin_and_calibration"],
        skin=skin, hand_size=size,
        demo_success_rate=demos["success_rate"], demo_successes=demos["successes"], demos=len(demos["rows"]),
        demo_outcomes=demos["outcomes"], demo_robot=bool(args.robot), demo_rows=demos["rows"],
        wall_time_s=round(time.perf_counter() - t_start, 1),
    )


def _mpp() -> float:
    from scenes.hand.desk import TopCamera

    return TopCamera().metres_per_pixel()


def report_table(r: dict) -> str:
    lines = ["hand-images benchmark (seed %d, %d images/class/subject, %d subjects, 4-fold CV by subject)"
             % (r["seed"], r["per_class_images"], r["subjects"]), ""]
    lines.append("skin segmentation          light  precision  recall    F1   usable hand")
    for m in SKIN_MODELS:
        for light in ("on", "off"):
            s = r["skin"][m][light]
            lines.append(f"  {m:<24} {light:<5}  {s['precision']:9.3f}  {s['recall']:6.3f}  {s['f1']:5.3f}"
                         f"  {s['usable_hand_rate']:8.3f}")
    lines += ["", "held-out accuracy per class (four-fold, unseen subjects)",
              "  class        " + "".join(f"{k:>11}" for k in ("cnn", "eigenface", "fourier"))]
    for c in HAND_SHAPES:
        lines.append(f"  {c:<12} " + "".join(f"{r['per_class'][k][c]:11.3f}" for k in ("cnn", "eigenface", "fourier")))
    lines.append(f"  {'total':<12} " + "".join(f"{r[k + '_accuracy']:11.3f}" for k in ("cnn", "eigenface", "fourier")))
    lines.append(f"  {'ms/image':<12} " + "".join(f"{r[k + '_ms_per_image']:11.4f}"
                                                  for k in ("cnn", "eigenface", "fourier")))
    lines.append(f"  (skin + calibration front end: {r['front_end_ms_per_image']:.2f} ms/image)")
    lines += ["", "held-out accuracy per subject (size, skin RGB)     " + "".join(f"{k:>11}" for k in ("cnn", "eigenface", "fourier"))]
    for i, row in enumerate(r["per_subject"]["cnn"]):
        who = f"{row['name']} x{row['scale']:.2f} ({', '.join(f'{c:.2f}' for c in row['skin_rgb'])})"
        lines.append(f"  {who:<47} " + "".join(f"{r['per_subject'][k][i]['accuracy']:11.3f}"
                                               for k in ("cnn", "eigenface", "fourier")))
    lines.append("CNN confusions (true -> predicted: images): " +
                 ", ".join(f"{t} -> {p}: {n}" for t, p, n in r["cnn_top_confusions"]))
    hs = r["hand_size"]
    lines += ["", "hand size (CNN): trained on sizes %s" % ", ".join(f"{r['subject_sizes'][i]:.2f}" for i in MIDDLE),
              "  untrained sizes:  " + ", ".join(f"{k} {v:.3f}" for k, v in hs["untrained"]["by_subject"].items()),
              f"  total untrained {hs['untrained']['cnn']:.3f}; after training on a first session of them: "
              f"{hs['trained']['cnn']:.3f}",
              f"  untrained sizes with the paper's fixed crop (no size normalisation): "
              f"{hs['untrained_fixed_crop']['cnn']:.3f}",
              "  per class untrained: " + ", ".join(f"{c} {v:.2f}" for c, v in zip(HAND_SHAPES, hs["untrained"]["per_class"])),
              "  per class trained:   " + ", ".join(f"{c} {v:.2f}" for c, v in zip(HAND_SHAPES, hs["trained"]["per_class"])),
              "", f"end to end: {r['demo_successes']}/{r['demos']} demonstrations reproduced"
              + (" by the UR3" if r["demo_robot"] else " in the recognised program")
              + f" (success rate {r['demo_success_rate']:.2f})"]
    lines += demo_lines(r)
    lines.append(f"\nwall time {r['wall_time_s']:.0f} s")
    return "\n".join(lines)


def demo_lines(r: dict) -> list[str]:
    out = ["  " + ", ".join(f"{k} {v}" for k, v in r["demo_outcomes"].items())]
    for row in r["demo_rows"]:
        if not row["success"]:
            out.append(f"  {row['outcome']}: {','.join(row['order'])} seed {row['seed']} -> {row['recognised_order']} "
                       f"{'; '.join(row.get('refused', []))[:300]}")
    return out


def run_seeds(args) -> dict:
    """Part 2 (held-out shape accuracy, four folds) on every dataset seed of ``--seeds``."""
    t_start = time.perf_counter()
    rows = []
    for seed in args.seeds:
        t0, c0 = time.perf_counter(), time.process_time()
        part = shape_folds(args, seed, with_skin=False)
        worst = min(part["per_subject"]["cnn"], key=lambda row: row["accuracy"])
        weakest = min(part["per_class"]["cnn"].items(), key=lambda kv: kv[1])
        rows.append(dict(seed=seed, cnn=part["accuracy"]["cnn"], eigenface=part["accuracy"]["eigenface"],
                         fourier=part["accuracy"]["fourier"], folds=[f["cnn"] for f in part["folds"]],
                         worst_subject=worst, weakest_shape=list(weakest),
                         per_class=part["per_class"], per_subject=part["per_subject"],
                         cnn_confusion=part["confusion"], cnn_top_confusions=top_confusions(part["confusion"]),
                         unusable=int((~part["ok"]).sum()), cnn_ms_per_image=part["timing"]["cnn"],
                         wall_s=round(time.perf_counter() - t0, 1), cpu_s=round(time.process_time() - c0, 1)))
        log(f"seed {seed}: CNN {rows[-1]['cnn']:.4f}, Eigenface {rows[-1]['eigenface']:.4f}, "
            f"Fourier {rows[-1]['fourier']:.4f}")
    return dict(benchmark="hand-images", part="shapes by dataset seed", seeds=list(args.seeds),
                per_class_images=args.per_class, epochs=args.epochs, cnn_members=args.members, rows=rows,
                min_cnn=min(r["cnn"] for r in rows),
                cnn_above_both_baselines=all(r["cnn"] > max(r["eigenface"], r["fourier"]) for r in rows),
                wall_time_s=round(time.perf_counter() - t_start, 1))


def seeds_table(r: dict) -> str:
    lines = [f"hand-images: held-out accuracy by dataset seed ({r['per_class_images']} images/class/subject, "
             f"{r['epochs']} epochs, {r['cnn_members']} CNN, 4-fold CV by subject)", "",
             "  seed     CNN  Eigenface  Fourier   CNN folds                  worst subject (CNN)        "
             "weakest shape   ms/image"]
    for row in r["rows"]:
        w = row["worst_subject"]
        lines.append(f"  {row['seed']:>4}  {row['cnn']:.4f}   {row['eigenface']:.4f}   {row['fourier']:.4f}   "
                     + " ".join(f"{x:.3f}" for x in row["folds"])
                     + f"   {w['name']} x{w['scale']:.2f} {w['accuracy']:.3f}   "
                     f"{row['weakest_shape'][0]} {row['weakest_shape'][1]:.3f}   {row['cnn_ms_per_image']:.4f}")
    for row in r["rows"]:
        lines.append(f"  seed {row['seed']} CNN confusions: " +
                     ", ".join(f"{t} -> {p}: {n}" for t, p, n in row["cnn_top_confusions"]))
    lines.append(f"\nlowest CNN {r['min_cnn']:.4f}; CNN above both baselines on every seed: "
                 f"{'yes' if r['cnn_above_both_baselines'] else 'no'}; wall time {r['wall_time_s']:.0f} s")
    return "\n".join(lines)


def run_demos_only(args) -> dict:
    """Part 5 alone with a trained model file (default: the shipped seed-0 recogniser)."""
    t_start, c_start = time.perf_counter(), time.process_time()
    recogniser = HandImageRecogniser.load(args.models) if args.models else HandImageRecogniser.load()
    log(f"{args.demos} random demonstrations of stream {args.seed} end to end" + (" (with the UR3)" if args.robot else ""))
    demos = run_demos(recogniser, args.demos, args.seed, args.robot)
    return dict(benchmark="hand-images", part="demonstrations", seed=args.seed, models=args.models or "shipped",
                demo_success_rate=demos["success_rate"], demo_successes=demos["successes"], demos=len(demos["rows"]),
                demo_outcomes=demos["outcomes"], demo_robot=bool(args.robot), demo_rows=demos["rows"],
                demo_seeds=[row["seed"] for row in demos["rows"]],
                wall_time_s=round(time.perf_counter() - t_start, 1), cpu_time_s=round(time.process_time() - c_start, 1))


def demos_table(r: dict) -> str:
    lines = [f"hand-images: end to end, stream {r['seed']} ({r['models']} models): {r['demo_successes']}/{r['demos']} "
             "demonstrations reproduced" + (" by the UR3" if r["demo_robot"] else " in the recognised program")
             + f" (success rate {r['demo_success_rate']:.3f})"]
    lines += demo_lines(r)
    lines.append(f"\nwall time {r['wall_time_s']:.0f} s, CPU time {r['cpu_time_s']:.0f} s")
    return "\n".join(lines)


def write_out(r: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "report.json", r)
    atomic_write(out / "report.md", "```\n" + report_table(r) + "\n```\n")
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    x = np.arange(len(HAND_SHAPES))
    for i, k in enumerate(("cnn", "eigenface", "fourier")):
        ax[0].bar(x + (i - 1) * 0.27, [r["per_class"][k][c] for c in HAND_SHAPES], 0.27, label=k)
    ax[0].set_xticks(x, HAND_SHAPES, rotation=30)
    ax[0].set_ylim(0, 1.02)
    ax[0].set_title("held-out accuracy per class")
    ax[0].legend()
    cm = np.array(r["cnn_confusion"])
    ax[1].imshow(cm, cmap="Blues")
    labels = ["none"] + list(HAND_SHAPES)
    ax[1].set_xticks(range(8), labels, rotation=45)
    ax[1].set_yticks(range(8), labels)
    for (i, j), v in np.ndenumerate(cm):
        if v:
            ax[1].text(j, i, str(v), ha="center", va="center", fontsize=7)
    ax[1].set_title("CNN confusion (rows: true, cols: predicted)")
    fig.tight_layout()
    with atomic_output(out / "accuracy.png", suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def check_arguments(args) -> None:
    """Refuse settings the experiment cannot run with before anything is rendered."""
    from gestures.errors import GestureError

    if args.seed < 0:
        raise GestureError(f"--seed must be 0 or more, got {args.seed}")
    if args.per_class < MIN_PER_CLASS:
        raise GestureError(f"--per-class must be at least {MIN_PER_CLASS} (images per subject and shape; "
                           f"the default is 100), got {args.per_class}")
    if args.epochs < 1:
        raise GestureError(f"--epochs must be at least 1, got {args.epochs}")
    if args.members < 1:
        raise GestureError(f"--members must be at least 1, got {args.members}")
    if args.demos < 0:
        raise GestureError(f"--demos must be 0 or more, got {args.demos}")
    if args.seeds is not None and args.only is not None:
        raise GestureError("--seeds measures the shape folds and --only demos the demonstrations: give one of them")
    if args.models is not None and args.only != "demos":
        raise GestureError("--models is for --only demos (the other parts train their own models)")
    if args.models is not None and not Path(args.models).is_file():
        raise GestureError(f"--models {args.models}: no such file")


def main(args) -> int:
    from sweeps import options

    check_arguments(args)
    options.check(args)
    if args.seeds is not None or args.only == "demos":
        r = run_seeds(args) if args.seeds is not None else run_demos_only(args)
        if args.out:
            out = Path(args.out)
            out.mkdir(parents=True, exist_ok=True)
            write_json(out / "report.json", r)
            table = seeds_table(r) if args.seeds is not None else demos_table(r)
            atomic_write(out / "report.md", "```\n" + table + "\n```\n")
        print(to_json(r) if args.json else (seeds_table(r) if args.seeds is not None else demos_table(r)))
        return 0
    r = run(args)
    if args.out:
        write_out(r, Path(args.out))
    if args.json:
        print(to_json(r))
    else:
        print(report_table(r))
    return 0
