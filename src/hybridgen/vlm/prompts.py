"""The two prompts of the paper's appendix "Querying Vision-Language Model", verbatim.

Copied from the paper source (the text between the triple quotes of each listing). The
constraint prompt ends with a "## Query" section whose task line is filled per task; the
listing's stray closing brace after "Query Video:" is a LaTeX artefact and is left out.
The per-subtask segments the paper pre-annotates on the video follow the query, when known.
"""

from __future__ import annotations

from collections.abc import Sequence

from .segments import VideoSegment

VIDEO_ANALYSIS_PROMPT = '''Video Analysis:
            In this video, you will see a robotic arm performing a task. The robotic arm has a limited set of predefined skills: it can grasp objects and move them to predefined target locations.

            Please analyze the video and identify the time segments where the robot's actions are too complex for its predefined skills.
            Specifically, please indicate the start and end times (in int seconds) of the video segments where the robot would need to rely on expert demonstration or an expert's data for task completion.

            The video can be seen as a sequence of basic motions, and your task is to identify time segments beyond "grasp" and "move to location".
            Respond with a list of time intervals that require expert knowledge in the format:
            ```json
            [
            {"start": <start_time_in_seconds>, "end": <end_time_in_seconds>},
            {"start": <start_time_in_seconds>, "end": <end_time_in_seconds>},
            ...
            ]
            ```
            For example,
            ```json
            [
            {"start": 2, "end": 4},
            {"start": 7, "end": 11}
            ]
            ```'''

CONSTRAINT_EXTRACTION_PROMPT = '''Constraint Extraction:
## Instructions
Suppose you are controlling a robot within the **RoboSuite simulation environment** to perform a series of object manipulation tasks. Your control is exerted by defining constraint functions in Python.  The task at hand is presented to you via an image depicting the scene, with crucial points (keypoints) highlighted and numbered. Accompanying this is a textual instruction outlining the objective.  For each task, adhere to these steps:

-  Dissect the task into distinct stages. *Crucially, grasping an object must always constitute its own separate stage.* Examples:
    -  "Pour tea from a teapot":
        -  3 stages: "Grasp the teapot", "Align the teapot spout with the cup's opening", and "Pour the liquid".
    - "Place the red block atop the blue block":
        - 3 stages: "Grasp the red block", "Lift and position the red block above the blue block", and "Release the red block onto the blue block."
    -  "Reorient a bouquet and place it upright in a vase":
        -  3 stages: "Grasp the bouquet's stem", "Reorient the bouquet to an upright position", and "Maintain upright orientation while lowering it into the vase."
- For every stage, formulate two types of constraints: "sub-goal constraints" and "path constraints."  "Sub-goal constraints" define conditions that *must be met at the conclusion of the stage*. "Path constraints" dictate conditions that *must hold true throughout the stage's execution*. Examples:
  - "Pour tea from a teapot":
    - "Grasp teapot" stage:
      - 1 sub-goal constraint: "The robot's end-effector must be aligned with the teapot's handle."
      - 0 path constraints.
    - "Align teapot with cup opening" stage:
      - 1 sub-goal constraint: "The teapot's spout should be positioned 10cm above the cup's opening."
      - 2 path constraints: "The robot must maintain its grasp on the teapot handle", "The teapot must remain upright to prevent spillage."
    - "Pour liquid" stage:
      - 2 sub-goal constraints: "The teapot's spout should be 5cm above the cup's opening", "The teapot must be tilted to initiate pouring."
      - 2 path constraints: "The robot must maintain its grasp on the teapot handle", "The teapot's spout must be directly above the cup's opening."
  - "Place the red block atop the blue block":
    -  "Grasp red block" stage:
      -  1 sub-goal constraint: "Align the end-effector with the red block."
      -  0 path constraints
    - "Lift and position/Release":
      - 1 sub-goal constraint: "the red block is 10cm on top of the blue block"
      - 1 path constraint: "The robot must still be grasping the red block".
  - "Reorient a bouquet and place it upright in a vase":
    -  "Grasp bouquet" stage:
       - 1 sub-goal constraint: "Align the end-effector with the bouquet stem."
       - 0 path constraints.
    - "Reorient bouquet" stage:
      - 1 sub-goal constraint: "The bouquet is oriented vertically (parallel to the z-axis)."
      - 1 path constraint: "The robot must maintain its grasp on the bouquet stem."
    -  "Maintain upright/Lower into vase" stage:
      -  2 sub-goal constraints: "The bouquet must remain upright (parallel to the z-axis)", "The base of the bouquet is 20cm above the vase opening."
      -  1 path constraint: "The robot must maintain its grasp on the bouquet stem."
-  Identify and record the keypoints that need to be grasped during any grasping stages using the `grasp_keypoints` variable.
-  Specify the stage at the *end* of which the robot should release the grasped keypoints by setting the `release_keypoints` variable.

**Important Notes:**

-  Each constraint function accepts a dummy end-effector position (a 3D point) and an array of keypoint positions as input.  It returns a numerical cost; the constraint is considered satisfied if this cost is less than or equal to zero.
-  For each stage, you can define zero or more sub-goal constraints and zero or more path constraints.
-  *Strictly avoid using "if" statements within your constraint functions.*
- *Refrain from using path constraints when dealing with deformable objects like clothing or towels.*
-  *You do not need to implement collision avoidance. Concentrate solely on the actions required to successfully complete the task.*
-  Input parameters for the constraint functions are:
  -  `end_effector`: A NumPy array of shape `(3,)` representing the 3D position of the robot's end-effector.
  -  `keypoints`: A NumPy array of shape `(K, 3)` representing the 3D positions of the keypoints.
-  For any path constraint that necessitates the robot maintaining its grasp on a keypoint `i`, you can utilize the provided helper function `get_grasping_cost_by_keypoint_idx(i)`. Simply `return get_grasping_cost_by_keypoint_idx(i)` where `i` is the index of the relevant keypoint.
-  Within each function, you are permitted to use: native Python functions, any NumPy functions, and the `get_grasping_cost_by_keypoint_idx` function.
-  For a grasping stage, you should *only* define *one* sub-goal constraint. This constraint should associate the end-effector with the appropriate keypoint. No path constraints are needed for grasping stages.
-  To move a keypoint, the object associated with that keypoint *must* have been grasped in a preceding stage.
- The robot is limited to grasping *one* object at a time.
-  *Grasping must always be a distinct stage, separate from other actions.*
-  You can use two keypoints to define a vector. This vector can then be used to specify a rotation (by calculating the angle between the vector and a fixed axis, for example).
- Multiple keypoints can be used to define a surface or a volume.
-  The keypoint indices marked on the image, and in the `keypoints` array, start at 0.
- To specify a point `i` relative to another point `j`, your function should define an `offsetted_point` variable. This variable is calculated by adding the desired delta (offset) to keypoint `j`. Then, calculate the norm of the difference between keypoint `i` and this `offsetted_point`.
- If you need to specify a location that is *not* explicitly marked by a keypoint, try to define it using multiple keypoints (e.g., by taking the mean of several keypoints if the desired location lies at their center).

**Structure your output in a single python code block as follows:**
```python

# Explanation of the stages involved in the task.
# ...

num_stages = ?

### stage 1 sub-goal constraints (if any)
def stage1_subgoal_constraint1(end_effector, keypoints):
    """Explanation of the constraint."""
    ...
    return cost
# Add more sub-goal constraints if needed
...

### stage 1 path constraints (if any)
def stage1_path_constraint1(end_effector, keypoints):
    """Explanation of the constraint."""
    ...
    return cost
# Add more path constraints if needed
...

# repeat for more stages
...

"""
Summarize keypoints to be grasped in all grasping stages.
The length of the list should be equal to the number of stages.
For grapsing stage, write the keypoint index. For non-grasping stage, write -1.
"""
grasp_keypoints = [?, ..., ?]

"""
Summarize at **the end of which stage** the robot should release the keypoints.
The keypoint indices must appear in an earlier stage as defined in `grasp_keypoints` (i.e., a keypoint can only be released only if it has been grasped previously).
Only release object when it's necessary to complete the task, e.g., drop bouquet in the vase.
The length of the list should be equal to the number of stages.
If a keypoint is to be released at the end of a stage, write the keypoint index at the corresponding location. Otherwise, write -1.
"""
release_keypoints = [?, ..., ?]

```
'''

_QUERY = '''## Query
Query Task: "{task}"
Query Image:
Query Video:
'''


_SEGMENTS = '''Query Video Segments (each subtask of the demonstration, pre-annotated: seconds and frame indices of the query video at {fps:g} fps, end exclusive; write each stage's constraints for the subtask segment it belongs to):
{lines}
'''


def constraint_prompt(task_description: str, segments: Sequence[VideoSegment] = ()) -> str:
    """The constraint-extraction prompt for one task text (image and video follow as media).

    ``segments``: the demo video's pre-annotated subtask segments, listed after the query
    (the paper pre-annotates them so constraints fit each subtask); none: the listing alone.
    """
    prompt = CONSTRAINT_EXTRACTION_PROMPT + "\n" + _QUERY.format(task=task_description)
    if segments:
        prompt += _SEGMENTS.format(fps=segments[0].fps, lines="\n".join(s.line() for s in segments))
    return prompt
