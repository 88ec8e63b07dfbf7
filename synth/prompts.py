"""The prompts, exactly as the paper sends them (its section "Task Controller Construction"
and the arm example's prompt with an environment)."""

from __future__ import annotations

from .task import Task


def steps_prompt(task: Task) -> str:
    """`Steps for "<task>"`; with environment text, the paper's Task/Environment form."""
    if task.environment:
        return f"Task: {task.description}\nEnvironment: {task.environment}\nSteps for achieving the task:"
    return f'Steps for "{task.description}"'


def pddl_prompt(verb_phrase: str) -> str:
    """`Define an action "<verb phrase>" in PDDL`."""
    return f'Define an action "{verb_phrase}" in PDDL'
