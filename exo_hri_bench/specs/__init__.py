"""Task definitions: the physics tasks' specs (tasks/indego/*.json) and the reduced env's scenarios
(tasks/paper/*.json), parsed and validated.
"""

#: The physics tasks by name, and their files in tasks/indego/ (importing this loads no physics).
TASK_FILES = {
    "weak_muscle": "weak_muscle.json",
    "strong_muscle": "strong_muscle.json",
    "changing_intent": "changing_intent.json",
    "fatigue": "fatigue.json",
    "cohort": "cohort.json",
    "population": "population.json",
}
