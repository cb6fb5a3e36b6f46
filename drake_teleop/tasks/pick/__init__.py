"""The pick-and-place runner: trials of a task whose objects are primitives or model files
(every task other than the valve task's kind).

:mod:`.trial` is one trial (the mapping fitted on the task's frames, the bilateral diagram
with the task's objects, the ideal scripted operator, the success predicates judged at the
end); :mod:`.trials` a run's trials (their variations, the plan, ``summary.json`` and its
table: ``drake-teleop run TASK``); :mod:`.record` a trial recorded as an episode of a
LeRobot dataset; :mod:`.replay` an episode re-simulated from its recorded actions.
"""
