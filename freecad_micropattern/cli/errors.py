"""How the command line ends: its exit codes and the words of its error lines.

Exit codes: 0 success; 2 bad arguments or input (every MicroPatternError,
argparse errors, failed batch jobs); 1 an internal error (a bug); 130 when
interrupted (Ctrl-C).
"""

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE = 0, 1, 2
EXIT_INTERRUPTED = 130


def user_message(exc):
    """The text of a MicroPatternError in the command line's words.

    The engine and the CAD layer name settings as the API does (``pitch``,
    ``max_a``); when the error says which setting it is about, the option
    that sets it is added (``(option --pitch)``) unless the text names it.
    """
    text = str(exc)
    setting = getattr(exc, "setting", None)
    if setting:
        flag = "--" + str(setting).replace("_", "-")
        if flag not in text:
            text += " (option %s)" % flag
    return text


def internal_message(exc):
    """The line for an unexpected exception (a bug).

    ``internal error: RuntimeError: boom (please report)``
    """
    return "internal error: %s: %s (please report)" % (type(exc).__name__, exc)
