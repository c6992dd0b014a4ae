"""Config for real MimicGen: square.json template + what generate_core_configs.py sets for Square."""
import json, os, sys

PEER = os.environ.get("PEER", "/tmp/peer")
src = PEER + "/src/mg/mimicgen/exps/templates/robosuite/square.json"
for task in ("Square_D0", "Square_D1", "Square_D2"):
    c = json.load(open(src))
    e = c["experiment"]
    e["name"] = f"peer_{task}"
    e["source"]["dataset_path"] = PEER + "/mg_src.hdf5"
    e["source"]["n"] = 10
    e["generation"].update(path=PEER + "/mg_out", guarantee=False, num_trials=100, select_src_per_subtask=False)
    e["task"]["name"] = task
    e["max_num_failures"] = 25
    e["render_video"] = False
    e["num_demo_to_render"] = 0
    e["num_fail_demo_to_render"] = 0
    e["seed"] = 1
    c["obs"].update(collect_obs=True, camera_names=[])
    ts = c["task"]["task_spec"]
    for k, off in (("subtask_1", [10, 20]), ("subtask_2", None)):
        ts[k].update(subtask_term_offset_range=off, action_noise=0.05, num_interpolation_steps=5, num_fixed_steps=0)
    ts["subtask_1"].update(selection_strategy="nearest_neighbor_object", selection_strategy_kwargs={"nn_k": 3})
    json.dump(c, open(f"{PEER}/mg_cfg/{task}.json", "w"), indent=2)
