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


def file_version(folder: str, filename: str) -> int:
    """The ``version`` a task data file (``tasks/<folder>/<filename>``) states, read without
    validating the rest (the Gymnasium ids are made from it at import)."""
    import json
    from importlib import resources

    return int(json.loads(resources.files("exo_hri_bench.tasks").joinpath(folder, filename).read_text())["version"])
