"""One line for a user from an exception chain (the CLI's errors, the stress report's
crashes)."""

import re


def innermost(error):
    """The exception of a chain whose message says what went wrong: an error raised
    inside ``mi.render`` arrives wrapped by Dr.Jit's custom-op error ("... (see above)"),
    its own message in ``__cause__``."""
    while True:
        inner = error.__cause__ or (None if error.__suppress_context__ else error.__context__)
        if inner is None or (str(error) and 'see above' not in str(error)):
            return error
        error = inner


def error_line(error):
    """One line for a user: the innermost message of an exception chain (an error raised
    inside ``mi.render`` reaches here wrapped by Dr.Jit's custom-op error; one raised by a
    plugin while a scene loads, inside Mitsuba's message with a traceback), without
    source locations."""
    error = innermost(error)
    text = str(error).strip()
    where = ''
    if 'Traceback (most recent call last)' in text:
        where = text.split(': failed to instantiate')[0]
        text = text.splitlines()[-1].split(': ', 1)[-1]
    text = ' '.join(text.split()) or type(error).__name__
    text = re.sub(r'^(\[[\w.]+:\d+\] )?(mi_pcb: )?', '', text)
    where = re.sub(r'^\[[\w.]+:\d+\] (At )?', '', where)
    if where and where not in text:
        text += f' (in {where})'
    if isinstance(error, OSError) and error.filename and str(error.filename) not in text:
        text += f": '{error.filename}'"
    return text
