"""The exception hierarchy. Every message quotes the input that caused it."""


class VerifsaError(Exception):
    """Base of every error the pipeline reports to a user (exit code 2 on the command line)."""


class TaskError(VerifsaError):
    """A task package (task.yaml and the files it names) is missing or malformed."""


class FormulaError(VerifsaError):
    """A guard or LTL formula does not parse, or names an unknown proposition."""


class GlmError(VerifsaError):
    """A language-model backend failed, or a prompt is not in the replay transcript."""


class StepsError(VerifsaError):
    """The model's list of steps cannot be split into numbered steps."""


class GrammarError(VerifsaError):
    """A step does not fit the keyword grammar of the paper's Table 1."""


class PddlError(VerifsaError):
    """A PDDL answer has no usable precondition/effect, or is ambiguous."""


class MatchError(VerifsaError):
    """A condition or action phrase matches no proposition/action, or several equally well."""


class ControllerError(VerifsaError):
    """A controller (IR) is inconsistent: unknown states, props or actions, bad format."""


class ModelError(VerifsaError):
    """An environment model file is malformed."""


class CheckerError(VerifsaError):
    """The model checker failed to run, or its result could not be trusted."""
