"""The one exception type for bad user input, and the one place messages are made one line.

Everything a user can get wrong (a scenario key, a controller name, a file) raises
:class:`InputError` with one line that names the field; the CLI prints that line
and exits with code 2. Whatever a message quotes from the input (a key, a file name,
a TOML string), :func:`one_line` escapes its control and line-break characters, so
the message stays one line: ``InputError.__str__`` and the CLI both pass through it.
"""


#: Longest message [characters]; a longer one (quoting a huge input) is cut, ending in "...".
MAX_MESSAGE = 1000


def one_line(text) -> str:
    r"""``text`` as one printable line: line breaks, tabs and other control characters escaped.

    Characters that are not printable (``str.isprintable``: the C0/C1 controls, the Unicode
    line and paragraph separators, format characters) become ``\n``, ``\t``, ``\x1b``,
    ``\u2028``, ...; a plain space stays. Surrounding whitespace is stripped.

    Parameters
    ----------
    text : object
        Anything with a ``str()``.

    Returns
    -------
    str
        One line of at most :data:`MAX_MESSAGE` characters.
    """
    s = str(text).strip()
    if len(s) > MAX_MESSAGE:
        s = s[:MAX_MESSAGE - 3] + "..."
    if s.isprintable():
        return s
    out = []
    for ch in s:
        if ch.isprintable() or ch == " ":
            out.append(ch)
        else:
            out.append(ch.encode("unicode_escape").decode("ascii"))  # "\n", "\x1b", "\u2028", ...
    s = "".join(out)
    return s if len(s) <= MAX_MESSAGE else s[:MAX_MESSAGE - 3] + "..."


class InputError(ValueError):
    """Bad user input; ``str(err)`` is one line naming the field (see :func:`one_line`)."""

    def __str__(self) -> str:
        return one_line(super().__str__())


def check_not_cwd_or_home(target, field: str = "--out"):
    """Refuse the current or the home directory, or one containing either, as an output; the
    resolved target (a ``Path``).

    Raises
    ------
    InputError
        Even with ``--force``: it must never be one typo from ``rm -r ~``.
    """
    import os
    from pathlib import Path

    real = Path(os.path.realpath(target))
    cwd = Path(os.path.realpath(os.getcwd()))
    if real == cwd or real in cwd.parents:
        raise InputError(f"{field}: {target} is the current directory or contains it; name a new directory")
    home = Path(os.path.realpath(Path.home()))
    if real == home or real in home.parents:
        raise InputError(f"{field}: {target} is the home directory or contains it; name a new directory")
    return real


def check_out_dir(out, field: str = "--out") -> None:
    """Raise :class:`InputError` unless ``out`` is, or can be created as, a writable directory.

    Every command that writes a directory calls this before any work, so that bad input leaves
    the disk as it was; nothing is created. An empty path (``--out ''``) is refused rather than
    read as the current directory, and so are the current and the home directory and any
    directory containing one of them (:func:`check_not_cwd_or_home`). The rules for an existing
    directory (replace a complete fxtquad output, refuse other files unless ``--force``) are
    :func:`fxtquad.outputs.check_target`'s.
    """
    import os
    from pathlib import Path

    if not str(out).strip():  # '' or blanks (a Path('') is '.': refused below as the current directory)
        raise InputError(f"{field}: empty path (give a directory name)")
    out = Path(out)
    try:
        if out.exists() and not out.is_dir():
            raise InputError(f"{field}: {out} exists and is not a directory")
        parent = out if out.exists() else out.parent
        while not parent.exists():
            parent = parent.parent
    except (OSError, ValueError) as err:  # name too long, NUL byte, ...
        raise InputError(f"{field}: not a usable path ({err})") from None
    if not parent.is_dir():
        raise InputError(f"{field}: {parent} is not a directory, so {out} cannot be created")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{field}: {parent} is not writable")
    check_not_cwd_or_home(out, field)


def validation_message(err, prefix: str = "", tags=None) -> str:
    """One line naming the first offending field of a pydantic ``ValidationError``.

    Parameters
    ----------
    err : pydantic.ValidationError
    prefix : str
        Dotted location prepended to the field path (e.g. ``"vehicle"``).
    tags : mapping of str to collection of str
        For each tagged-union field, its discriminator values, left out of the path
        (pydantic puts the tag into the location of an error inside a union member:
        ``reference.spiral.radius`` becomes ``reference.radius``). Only a tag right after
        its own field is dropped, so a field that shares a tag's name (``step``) is kept.
    """
    tags = tags or {}
    e = err.errors()[0]
    raw = list(e["loc"])
    keep = [p for i, p in enumerate(raw)
            if not (i > 0 and isinstance(p, str) and p in tags.get(str(raw[i - 1]), ()))]
    loc = ".".join(str(p) for p in keep)
    msg = e["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if not loc and not prefix and ": " in msg:
        return msg  # a check across tables names its own field ("sensors.delay: ...")
    loc = f"{prefix}.{loc}" if prefix and loc else (prefix or loc or "scenario")
    extra = ""
    if e["type"] not in ("missing", "extra_forbidden") and "input" in e and not isinstance(e["input"], dict):
        extra = f" (got {e['input']!r})"
    more = len(err.errors()) - 1
    tail = f"; and {more} more problem(s)" if more else ""
    return f"{loc}: {msg}{extra}{tail}"
