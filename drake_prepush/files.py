"""The one boundary for files: every input file is read, and every output file written, here.

Reading (`read_text`, `read_yaml`, `read_json`) refuses, each with one PrepushError line naming the
file, the field path where known and the limit:

* a path that is missing, a directory, not a regular file (a pipe or device would block or never
  end), unreadable (permission, I/O error, over-long name) or larger than MAX_BYTES (MAX_YAML_BYTES
  for YAML, which parses about ten times slower than JSON);
* bytes that are not UTF-8 text (UTF-16, Latin-1, binary with NUL bytes);
* YAML aliases that expand to more than MAX_NODES nodes ("billion laughs"), recursive aliases, and
  nesting deeper than MAX_DEPTH in YAML or JSON (checked before the parser recurses);
* numbers beyond float range (an integer above 1.8e308), NaN or infinities, and strings with
  unpaired surrogates (JSON "\\ud800"), which cannot be printed.

Writing: `check_writable` (and `check_folder` for output folders) runs before any long work, so a
bad path fails in a second instead of after the solve. `write_atomic` and `atomic_output` write a
temporary file in the target's folder and rename it over the target, with the user's normal
permissions (0o666 minus the umask); if that fails at the end of a long run the result is saved
in the system's temporary folder and the error says where.

`quote(value)` is how every error message shows a value: at most QUOTE_CHARS characters, never
expanding a huge or shared structure.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import reprlib
import stat
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import yaml

from drake_prepush.errors import PrepushError

MAX_BYTES = 4 * 1024 * 1024     # largest input file (a 10,000-segment plan is about 3 MB)
MAX_YAML_BYTES = 1024 * 1024    # largest YAML file (a scenario is a few kB; YAML parses at under 1 MB/s)
MAX_DEPTH = 64                  # deepest nesting of lists and mappings
MAX_NODES = 100_000             # YAML values after expanding aliases (a scenario has a few hundred)
QUOTE_CHARS = 200               # longest quoted value in an error message
PLOT_SUFFIXES = (".png", ".pdf", ".svg")


class FileError(PrepushError):
    """An input file cannot be read or parsed, or an output path cannot be written."""


# ----------------------------------------------------------------------------- quoting values

class _Quoter(reprlib.Repr):
    """repr() that never expands a large structure or prints a huge integer."""

    def __init__(self):
        super().__init__()
        self.maxlevel, self.maxlist, self.maxtuple, self.maxdict = 4, 8, 8, 8
        self.maxstring, self.maxother, self.maxlong = 120, 120, 40

    def repr_int(self, value, level):
        if value.bit_length() > 128:
            exponent = math.floor(math.log10(abs(value)))      # a float: may round up at 99...9
            exponent -= 10 ** exponent > abs(value)
            return f"<integer of {exponent + 1} digits>"
        return repr(value)

    def repr_ndarray(self, value, level):
        return self.repr1(value.tolist() if value.size <= 64 else f"<array of shape {value.shape}>", level)


_QUOTER = _Quoter()


def quote(value: Any, limit: int = QUOTE_CHARS) -> str:
    """A short repr of `value` for an error message: at most `limit` characters."""
    try:
        text = _QUOTER.repr(value)
    except Exception:                  # a value whose repr fails must not hide the error itself
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def clip(text: str, limit: int = QUOTE_CHARS) -> str:
    """Text cut to at most `limit` characters (for messages that are not values)."""
    text = str(text)
    return text if len(text) <= limit else text[:limit - 3] + "..."


# ----------------------------------------------------------------------------- reading

def _describe(error: OSError) -> str:
    return error.strerror or str(error)


def read_bytes(path, what: str = "file", limit: int = MAX_BYTES) -> bytes:
    """The file's bytes; FileError if it is missing, not a regular file, unreadable or too large."""
    name = str(path)
    if not name:
        raise FileError(f"{what}: expected a file path, got ''")
    try:
        info = os.stat(name)
    except FileNotFoundError:
        raise FileError(f"{name}: {what} not found") from None
    except (OSError, ValueError) as error:
        reason = _describe(error) if isinstance(error, OSError) else str(error)
        raise FileError(f"{quote(name)}: cannot read the {what} ({reason})") from None
    if stat.S_ISDIR(info.st_mode):
        raise FileError(f"{name}: is a directory, expected a {what}")
    if not stat.S_ISREG(info.st_mode):
        raise FileError(f"{name}: is not a regular file (a pipe, socket or device), expected a {what}")
    if info.st_size > limit:
        raise FileError(f"{name}: the {what} is {info.st_size} bytes, larger than the limit of {limit} bytes")
    try:
        with open(name, "rb") as stream:
            data = stream.read(limit + 1)
    except OSError as error:
        raise FileError(f"{name}: cannot read the {what} ({_describe(error)})") from None
    if len(data) > limit:
        raise FileError(f"{name}: the {what} is larger than the limit of {limit} bytes")
    return data


def read_text(path, what: str = "file", limit: int = MAX_BYTES) -> str:
    """The file as UTF-8 text (a UTF-8 byte-order mark is allowed); FileError otherwise."""
    data = read_bytes(path, what, limit)
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise FileError(f"{path}: the {what} is UTF-16 text, expected UTF-8")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise FileError(f"{path}: the {what} is binary (a NUL byte at offset {nul}), expected UTF-8 text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        byte = data[error.start]
        raise FileError(f"{path}: the {what} is not UTF-8 text (byte 0x{byte:02x} at offset {error.start}; "
                        "save it as UTF-8)") from None


def _field(path: list) -> str:
    text = ""
    for key in path:
        if not isinstance(key, int):       # a key from the file: printable and short
            key = clip(str(key).encode("utf-8", "backslashreplace").decode("utf-8"), 60)
        text += f"[{key}]" if isinstance(key, int) else (f".{key}" if text else key)
    return text or "<top level>"


def check_numbers(data: Any, source: str, *, allow_nonfinite: bool = False) -> None:
    """FileError at the first integer beyond float range, (unless allowed) NaN or infinity, or a
    string that is not valid Unicode."""
    seen: set[int] = set()
    stack: list[tuple[Any, list]] = [(data, [])]
    while stack:
        value, path = stack.pop()
        if isinstance(value, bool):
            continue
        if isinstance(value, int):
            if abs(value) > 1.7976931348623157e308:
                raise FileError(f"{source}: field '{_field(path)}' = {quote(value)}: expected a number "
                                "within float range (|x| <= 1.8e308)")
        elif isinstance(value, float):
            if not allow_nonfinite and not math.isfinite(value):
                raise FileError(f"{source}: field '{_field(path)}' = {value!r}: expected a finite number")
        elif isinstance(value, str):
            _require_unicode(value, source, path)
        elif isinstance(value, (dict, list)):
            if id(value) in seen:
                continue
            seen.add(id(value))
            items = value.items() if isinstance(value, dict) else enumerate(value)
            for key, child in items:
                if isinstance(key, str):
                    _require_unicode(key, source, path + [key])
                stack.append((child, path + [key]))


def _require_unicode(text: str, source: str, path: list) -> None:
    """JSON's "\\ud800" escapes give strings that cannot be printed or written as UTF-8."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise FileError(f"{source}: field '{_field(path)}' = {quote(text)}: expected text without "
                        "unpaired surrogates (\\ud800-\\udfff)") from None


def _json_depth(text: str) -> int:
    """Deepest [ / { nesting of JSON text, strings skipped (vectorised: a 4 MB file takes ms)."""
    import re
    stripped = re.sub(r'"(?:[^"\\]|\\.)*"', '""', text)
    codes = np.frombuffer(stripped.encode("utf-8", "replace"), dtype=np.uint8)
    steps = np.zeros(codes.shape, dtype=np.int64)
    steps[(codes == ord("[")) | (codes == ord("{"))] = 1
    steps[(codes == ord("]")) | (codes == ord("}"))] = -1
    return int(np.cumsum(steps).max()) if steps.size else 0


def _too_many_digits(error: ValueError) -> str:
    if "digits" in str(error):
        import sys
        return (f"a number with more than {sys.get_int_max_str_digits()} digits "
                "(expected a number within float range, |x| <= 1.8e308)")
    return quote(str(error))


def _yaml_problem(error: yaml.YAMLError) -> str:
    """The parser's problem and where, on one line."""
    if isinstance(error, yaml.MarkedYAMLError):
        problem = error.problem or error.context or type(error).__name__
        mark = error.problem_mark or error.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        return f"{clip(problem)}{where}"
    return clip(str(error).splitlines()[0] if str(error) else type(error).__name__)


def parse_json(text: str, source: str, what: str = "JSON file") -> Any:
    """JSON text to data, refusing deep nesting, numbers beyond float range and NaN/Infinity."""
    depth = _json_depth(text)
    if depth > MAX_DEPTH:
        raise FileError(f"{source}: the {what} nests {depth} levels deep, more than the limit of {MAX_DEPTH}")

    def constant(name):
        raise FileError(f"{source}: the {what} holds {name}, expected finite numbers only")

    try:
        data = json.loads(text, parse_constant=constant)
    except json.JSONDecodeError as error:
        raise FileError(f"{source}: not valid JSON (line {error.lineno}, column {error.colno}: {error.msg})") from None
    except ValueError as error:        # int() refuses more than sys.get_int_max_str_digits() digits
        raise FileError(f"{source}: not a valid {what}: {_too_many_digits(error)}") from None
    except RecursionError:
        raise FileError(f"{source}: the {what} nests too deep (limit {MAX_DEPTH} levels)") from None
    check_numbers(data, source)
    return data


def read_json(path, what: str = "JSON file", limit: int = MAX_BYTES) -> Any:
    """Reads and parses a JSON file through every check of this module."""
    return parse_json(read_text(path, what, limit), str(path), what)


_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)   # libyaml when present: 10x faster


def _yaml_depth_check(text: str, source: str) -> None:
    """FileError if the YAML nests deeper than MAX_DEPTH, from its event stream (the parser is a
    state machine; only the composer recurses, and it runs after this check)."""
    depth = 0
    starts = (yaml.SequenceStartEvent, yaml.MappingStartEvent)
    ends = (yaml.SequenceEndEvent, yaml.MappingEndEvent)
    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, starts):
            depth += 1
            if depth > MAX_DEPTH:
                raise FileError(f"{source}: the YAML nests more than {MAX_DEPTH} levels deep "
                                f"(line {event.start_mark.line + 1}), more than the limit")
        elif isinstance(event, ends):
            depth -= 1


def _expanded_size(root: yaml.Node, source: str) -> None:
    """FileError if the node graph, with every alias expanded, has more than MAX_NODES nodes or a
    cycle (a recursive alias). Shared nodes are sized once (memoised), so the bomb costs nothing."""
    sizes: dict[int, int] = {}
    on_stack: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        children = []
        if isinstance(node, yaml.SequenceNode):
            children = node.value
        elif isinstance(node, yaml.MappingNode):
            children = [item for pair in node.value for item in pair]
        if done:
            on_stack.discard(id(node))
            sizes[id(node)] = 1 + sum(sizes[id(child)] for child in children)
            if sizes[id(node)] > MAX_NODES:
                raise FileError(f"{source}: the YAML holds more than {MAX_NODES} values with its aliases "
                                "expanded, more than the limit")
            continue
        if id(node) in sizes:
            continue
        if id(node) in on_stack:
            raise FileError(f"{source}: the YAML holds a recursive alias (a value that contains itself)")
        on_stack.add(id(node))
        stack.append((node, True))
        stack.extend((child, False) for child in children if id(child) not in sizes)


def parse_yaml(text: str, source: str) -> Any:
    """YAML text to data with the limits of this module (safe types only, one document)."""
    try:
        _yaml_depth_check(text, source)
        loader = _LOADER(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            _expanded_size(node, source)
            data = loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.YAMLError as error:
        raise FileError(f"{source}: not valid YAML: {_yaml_problem(error)}") from None
    except ValueError as error:        # int() refuses more than sys.get_int_max_str_digits() digits
        raise FileError(f"{source}: not a valid YAML file: {_too_many_digits(error)}") from None
    except (TypeError, RecursionError) as error:
        raise FileError(f"{source}: not a valid YAML file ({quote(str(error))})") from None
    check_numbers(data, source)
    return data


def read_yaml(path, what: str = "YAML file", limit: int = MAX_YAML_BYTES) -> Any:
    """Reads and parses a YAML file through every check of this module."""
    return parse_yaml(read_text(path, what, limit), str(path))


# ----------------------------------------------------------------------------- writing

def check_writable(path, what: str, suffixes=None) -> Path:
    """Returns Path(path) if a file can be written there, else FileError naming `what` (an option).

    Refuses '', an existing directory, a path whose folder is missing or a file, a folder we
    cannot create files in, an existing read-only file and (with `suffixes`) another extension.
    """
    name = str(path) if path is not None else ""
    if not name:
        raise FileError(f"{what} '': expected a file path")
    target = Path(name)
    try:
        if target.is_dir() or name.endswith(os.sep):
            raise FileError(f"{what} {quote(name)}: is a directory, expected a file path")
        if suffixes and target.suffix.lower() not in suffixes:
            raise FileError(f"{what} {quote(name)}: expected a file name ending in {', '.join(suffixes)}")
        folder = target.parent
        if not folder.exists():
            raise FileError(f"{what} {quote(name)}: the folder {quote(str(folder))} does not exist")
        if not folder.is_dir():
            raise FileError(f"{what} {quote(name)}: {quote(str(folder))} is a file, not a folder")
        if target.exists() and not os.access(target, os.W_OK):
            raise FileError(f"{what} {quote(name)}: the file exists and is read-only")
    except (OSError, ValueError) as error:
        reason = _describe(error) if isinstance(error, OSError) else str(error)
        raise FileError(f"{what} {quote(name)}: cannot write there ({reason})") from None
    _probe(folder, f"{what} {quote(name)}")
    return target


def check_distinct(paths: dict) -> None:
    """FileError if two of {label: path} (None skipped) name the same file: an output would
    overwrite an input or another output."""
    seen: dict[str, str] = {}
    for label, path in paths.items():
        if path is None or str(path) == "":
            continue
        try:
            key = os.path.realpath(str(path))
        except (OSError, ValueError):
            continue
        if key in seen:
            raise FileError(f"{label} {quote(str(path))}: names the same file as {seen[key]}")
        seen[key] = label


def check_folder(path, what: str) -> Path:
    """Creates the output folder if needed and checks files can be written in it."""
    name = str(path) if path is not None else ""
    if not name:
        raise FileError(f"{what} '': expected a folder path")
    folder = Path(name)
    try:
        if folder.exists() and not folder.is_dir():
            raise FileError(f"{what} {quote(name)}: is a file, expected a folder")
        folder.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as error:
        reason = _describe(error) if isinstance(error, OSError) else str(error)
        raise FileError(f"{what} {quote(name)}: cannot create the folder ({reason})") from None
    _probe(folder, f"{what} {quote(name)}")
    return folder


def _probe(folder: Path, label: str) -> None:
    """Creates and removes a file in `folder`: the only test that also holds for root and ACLs."""
    try:
        handle, probe = tempfile.mkstemp(prefix=".prepush-probe-", dir=folder)
    except OSError as error:
        raise FileError(f"{label}: cannot write in the folder {quote(str(folder))} ({_describe(error)})") from None
    os.close(handle)
    os.unlink(probe)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_output(path, what: str = "output") -> Iterator[Path]:
    """Yields a temporary path in the target's folder (same suffix) to write; on success renames it
    over `path` with normal permissions. If that fails, the file is moved to the temporary folder and
    FileError says where."""
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    try:
        handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=folder)
        os.close(handle)
    except OSError as error:
        handle, temporary = tempfile.mkstemp(prefix=f"prepush-{target.stem}-", suffix=target.suffix)
        os.close(handle)
        first_error = error
    else:
        first_error = None
    try:
        yield Path(temporary)
    except BaseException:              # the caller's write failed: nothing complete to keep
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
    try:
        os.chmod(temporary, 0o666 & ~_umask())
        if first_error is not None:
            raise first_error
        os.replace(temporary, target)
    except OSError as error:
        saved = _rescue(temporary, target)
        where = f"; the result was saved to {saved}" if saved else ""
        raise FileError(f"{what} {target}: cannot write ({_describe(error)}){where}") from None


def _rescue(temporary: str, target: Path) -> str | None:
    """Moves a written temporary file to the system's temporary folder; its new path, or None."""
    if not os.path.exists(temporary) or os.path.getsize(temporary) == 0:
        return None
    if Path(temporary).parent == Path(tempfile.gettempdir()):
        return temporary
    handle, safe = tempfile.mkstemp(prefix=f"prepush-{target.stem}-", suffix=target.suffix)
    os.close(handle)
    try:
        with open(temporary, "rb") as source, open(safe, "wb") as copy:
            copy.write(source.read())
        os.unlink(temporary)
    except OSError:
        return temporary
    return safe


def write_atomic(path, data: str | bytes, what: str = "output") -> Path:
    """Writes text (UTF-8) or bytes to `path` atomically (see atomic_output)."""
    payload = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_output(path, what) as temporary:
        with open(temporary, "wb") as stream:
            stream.write(payload)
            stream.flush()
            os.fsync(stream.fileno())
    return Path(path)
