import json, shutil, sys, time
from pathlib import Path
from palop.learn.train import train_run
from palop.learn.classifiers import ClassifierConfig
from palop.evaluate.evaluation import evaluate_run
from palop.experiments.summary import cell_scores, write_summary


def main():
    exp = Path(sys.argv[1]); out = Path(sys.argv[2]); out.mkdir(parents=True, exist_ok=True)
    cells = []
    for run in sorted(exp.glob("*/gtd-*/run")):
        scene, seed = run.parent.parent.name, int(run.parent.name.split("-")[1])
        dst = out / f"{scene}-{seed}"
        if not (dst / "evaluation.json").exists():
            shutil.rmtree(dst, ignore_errors=True)
            shutil.copytree(run, dst, ignore=shutil.ignore_patterns("models", "evaluation*.json", "view.html", "frames.sqlite*", "checkpoint.pkl"))
            t = time.perf_counter()
            train_run(dst, ClassifierConfig(), workers=2)
            ev = evaluate_run(dst, exp / scene / "G")
            print(scene, seed, f"{time.perf_counter() - t:.0f} s", flush=True)
        ev = json.loads((dst / "evaluation.json").read_text())
        cells.append({"scene": scene, "seed": seed, "variant": "gtd", "evaluation": ev})
    write_summary(out, cells)
    print("done")


if __name__ == '__main__':
    main()
