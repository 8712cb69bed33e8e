"""How the command line ends: its exit codes and the words of its error lines.

Exit codes: 0 success; 2 bad arguments or input (every MicroPatternError,
argparse errors, failed batch jobs); 3 a textured solid that failed its own
checks (nothing written but the report); 1 an internal error (a bug); 130
when interrupted (Ctrl-C).
"""

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_CHECK = 0, 1, 2, 3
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


def check_message(exc, input_path, faces, report_path):
    """The line for a textured solid that failed its own checks (exit 3): what failed, on
    which faces of which file, where the figures are, and what to try."""
    text = str(exc)
    if text.startswith("texture check failed: "):
        text = text[len("texture check failed: "):]
    return ("error: the texture of %s (faces %s) failed its own checks: %s. No STEP file was "
            "written; the report %s has the figures. Try --strategy boolean, a smaller "
            "--tile-size, or --skip-boundary; if it still fails, please report the part"
            % (input_path, faces, text, report_path))


def internal_message(exc):
    """The line for an unexpected exception (a bug).

    ``internal error: RuntimeError: boom (please report)``
    """
    return "internal error: %s: %s (please report)" % (type(exc).__name__, exc)
