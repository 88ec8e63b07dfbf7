"""The prompts: the paper's two exactly as it sends them (its section "Task Controller
Construction" and the arm example's prompt with an environment), and verifsa's two additions,
the re-ask of an unusable answer and the repair prompt after a failed verification
(docs/grammar.md, "The prompts")."""

from __future__ import annotations

from verifsa.core.task import Task


def steps_prompt(task: Task) -> str:
    """`Steps for "<task>"`; with environment text, the paper's Task/Environment form."""
    if task.environment:
        return f"Task: {task.description}\nEnvironment: {task.environment}\nSteps for achieving the task:"
    return f'Steps for "{task.description}"'


def pddl_prompt(verb_phrase: str) -> str:
    """`Define an action "<verb phrase>" in PDDL`."""
    return f'Define an action "{verb_phrase}" in PDDL'


def clip(text: str, n: int = 200) -> str:
    """At most n characters of text, marked when cut."""
    return text if len(text) <= n else text[:n] + "…"


STEPS_REMINDER = ('Answer with the numbered steps only, one per line: "1. ...", "2. ...", and so on, '
                  "each a short sentence.")


def pddl_reminder(task: Task, event: bool) -> str:
    """The format a PDDL answer must have, with the task's predicates (its props)."""
    what = ("the Effect must name the predicate that is true once it has happened"
            if event else "name in the Precondition what must hold before it and in the Effect what it changes")
    return (f"Answer in exactly this form, using only the predicates {', '.join(task.prop_names)}; {what}:\n"
            "Action: <name>\nPrecondition: (and (<predicate>) (not (<predicate>)))\n"
            "Effect: (and (<predicate>) (not (<predicate>)))")


def reask_prompt(original: str, problem: str, reminder: str, attempt: int, retries: int) -> str:
    """The original prompt again, with what was wrong (quoted, at most ~200 characters) and a
    format reminder; `attempt` of `retries` makes every re-ask its own prompt."""
    return (f"{original}\n\nYour previous answer could not be used (re-ask {attempt} of {retries}): "
            f"{clip(problem)}\n{reminder}")


def repair_prompt(task: Task, steps: list[str], failures: list[str], legend: list[str], round_no: int) -> str:
    """The counterexample-guided repair prompt: the task, the model's previous steps, each failing
    spec in words and LTL with its counterexample in plain words (`failures`, one block each, see
    synth/repair.py), and what the props and actions mean (`legend`)."""
    head = f"Task: {task.description}" + (f"\nEnvironment: {task.environment}" if task.environment else "")
    numbered = "\n".join(f"{i}. {s}" for i, s in enumerate(steps, 1))
    n = len(failures)
    return (f"{head}\nYour steps for achieving the task were:\n{numbered}\n\n"
            f"A model checker proved that a controller following these steps violates "
            f"{'a requirement' if n == 1 else f'{n} requirements'} (repair round {round_no}).\n\n"
            + "\n\n".join(failures) + "\n\n"
            + "\n".join(legend) + "\n\n"
            "Revise the steps so that every requirement holds. Keep the style: short sentences with if, "
            "wait for, after, until and go to step. Answer with the complete numbered list of steps, "
            "one per line, and nothing else.")
