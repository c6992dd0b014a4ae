"""Run MimicGen's generate_dataset.py unchanged, timing DataGenerator.generate and counting EnvRobosuite.step (instrumentation only)."""
import json, os, runpy, sys, time

PEER = os.environ.get("PEER", "/tmp/peer")
import mimicgen.datagen.data_generator as DG
import robomimic.envs.env_robosuite as ER

log = open(sys.argv[1], "w")
orig_gen, orig_step = DG.DataGenerator.generate, ER.EnvRobosuite.step
cnt = {"steps": 0}
def step(self, *a, **k):
    cnt["steps"] += 1
    return orig_step(self, *a, **k)
def gen(self, *a, **k):
    t0, s0 = time.perf_counter(), cnt["steps"]
    out = orig_gen(self, *a, **k)
    log.write(json.dumps(dict(seconds=time.perf_counter() - t0, steps=cnt["steps"] - s0, success=bool(out["success"]),
                              src=[int(x) for x in out["src_demo_inds"]])) + "\n"); log.flush()
    return out
DG.DataGenerator.generate, ER.EnvRobosuite.step = gen, step
sys.argv = ["generate_dataset.py"] + sys.argv[2:]
runpy.run_path(PEER + "/src/mg/mimicgen/scripts/generate_dataset.py", run_name="__main__")
