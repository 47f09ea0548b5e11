"""Every public function, method and class of mlflc has a numpydoc docstring whose Parameters
section names exactly the parameters of its signature (in the style of python-control's
``docstrings_test.py``).

What is checked, module by module (every module of the package, imported by name):

- a public object is one whose name does not start with ``_`` and that the module defines
  (its ``__module__`` is the module), so imported names are checked where they are defined;
- it has a docstring;
- every parameter of its signature, except ``self`` and ``cls`` (``_cls``), appears in the docstring's
  Parameters section (``*args`` and ``**kwargs`` as ``*args`` and ``**kwargs``), and the section
  names no parameter that the signature lacks; a signature without parameters needs no section;
- a numba dispatcher (a compiled function) is checked through its ``py_func``;
- a class is checked against the parameters of the constructor it defines itself (``__init__``
  or ``__new__`` in its own namespace, as dataclasses and named tuples have); a class that
  inherits its constructor needs only a docstring, and its base is checked where it is defined;
- methods are those a class defines in its own namespace (static and class methods included,
  properties by their getter's docstring).

Two kinds of object document their parameters elsewhere, and are checked there instead:

- pydantic models (the sections of an experiment file, the claims file): their constructor's
  parameters are the model's fields, each documented beside its declaration by
  ``Field(description=...)`` (what a JSON schema of the file would carry), not repeated in a
  Parameters section that would drift from it. The test asks that every field it declares has a
  description.
- the command functions of ``mlflc.cli`` (those registered with typer): their parameters are
  typer options and arguments documented by their ``help=`` text, which is what ``mlflc --help``
  shows (``tests/test_cli_conventions.py`` checks that text). They need a docstring (typer's
  help for the command) but no Parameters section. Other functions in ``mlflc.cli`` are checked
  like any other.

Dataclasses and named tuples may document their generated constructor's parameters under
Attributes instead of Parameters (they are the same names); the check is the same.

Nothing is skipped: every module of the package is checked.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import inspect
import pkgutil
import types
import warnings

import numba
import numba.core.dispatcher
import pydantic
import pytest
from numpydoc.docscrape import FunctionDoc

import mlflc


def module_names() -> list[str]:
    """Every module of the mlflc package, by its dotted name.

    Returns
    -------
    list of str
        The package itself and every module and subpackage under it, sorted.
    """
    names = [mlflc.__name__]
    for info in pkgutil.walk_packages(mlflc.__path__, prefix=mlflc.__name__ + "."):
        names.append(info.name)
    return sorted(names)


def typer_commands() -> set[object]:
    """The callback functions that mlflc's typer apps register as commands or callbacks.

    Returns
    -------
    set
        The Python functions behind every command and callback of ``mlflc.cli.app`` and of the
        typer apps it adds, recursively.
    """
    importlib.import_module("mlflc.cli")  # its modules register their commands on import
    found: set[object] = set()
    pending = [importlib.import_module("mlflc.cli.app").app]
    while pending:
        typer_app = pending.pop()
        if typer_app.registered_callback is not None and typer_app.registered_callback.callback is not None:
            found.add(typer_app.registered_callback.callback)
        for command in typer_app.registered_commands:
            found.add(command.callback)
        for group in typer_app.registered_groups:
            pending.append(group.typer_instance)
    return found


def signature_names(function) -> list[str] | None:
    """The parameter names a docstring of ``function`` must document.

    Parameters
    ----------
    function : callable
        A plain Python function, method or constructor.

    Returns
    -------
    list of str or None
        The names of its signature without ``self`` and ``cls`` (``_cls`` in a named tuple's
        constructor), ``*args`` and ``**kwargs``
        with their stars; None when the signature cannot be read (a builtin).
    """
    try:
        signature = inspect.signature(function)
    except (TypeError, ValueError):
        return None
    names = []
    for i, parameter in enumerate(signature.parameters.values()):
        if i == 0 and parameter.name in ("self", "cls", "_cls"):  # _cls: a named tuple's __new__
            continue
        if parameter.kind is inspect.Parameter.VAR_POSITIONAL:
            names.append("*" + parameter.name)
        elif parameter.kind is inspect.Parameter.VAR_KEYWORD:
            names.append("**" + parameter.name)
        else:
            names.append(parameter.name)
    return names


def documented_names(docstring: str, where: str, sections: tuple[str, ...] = ("Parameters",)) -> list[str]:
    """The parameter names that sections of a numpydoc docstring list.

    Parameters
    ----------
    docstring : str
        The docstring, as ``inspect.getdoc`` gives it.
    where : str
        The object's dotted name, for the warnings numpydoc raises.
    sections : tuple of str
        The sections to read, e.g. ``("Parameters",)``.

    Returns
    -------
    list of str
        Each name of the section; an entry ``a, b : float`` counts as two names.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            doc = FunctionDoc(None, doc=docstring)
        except Warning as warning:
            raise AssertionError(f"{where}: numpydoc cannot parse the docstring: {warning}") from None
    names = []
    for section in sections:
        for parameter in doc[section]:
            names.extend(name.strip() for name in parameter.name.split(","))
    return names


def parameter_problems(
    function, docstring: str | None, where: str, sections: tuple[str, ...] = ("Parameters",)
) -> list[str]:
    """What is wrong with one callable's docstring, as lines of the test's report.

    Parameters
    ----------
    function : callable
        The function, method or constructor whose signature the docstring must document.
    docstring : str or None
        Its docstring (for a class, the class's own).
    where : str
        The object's dotted name, to start each line with.
    sections : tuple of str
        The sections that may document the parameters.

    Returns
    -------
    list of str
        Empty when the docstring is there and names exactly the signature's parameters.
    """
    if not docstring:
        return [f"{where}: no docstring"]
    expected = signature_names(function)
    if expected is None:
        return []
    try:
        documented = documented_names(docstring, where, sections)
    except AssertionError as error:
        return [str(error)]
    problems = []
    section = " or ".join(sections)
    missing = [name for name in expected if name not in documented]
    if missing:
        problems.append(f"{where}: {section} lacks {', '.join(missing)}")
    extra = [name for name in documented if name not in expected]
    if extra:
        problems.append(f"{where}: {section} names {', '.join(extra)}, not in the signature")
    return problems


def unwrap(obj):
    """The plain Python function behind a numba dispatcher, or ``obj`` itself.

    Parameters
    ----------
    obj : object
        Anything a module or class namespace holds.

    Returns
    -------
    object
        ``obj.py_func`` for a compiled function, else ``obj``.
    """
    if isinstance(obj, numba.core.dispatcher.Dispatcher):
        return obj.py_func
    return obj


def class_problems(cls: type, where: str) -> list[str]:
    """What is wrong with a class's docstrings: its own, its constructor's and its methods'.

    Parameters
    ----------
    cls : type
        A class a module of mlflc defines.
    where : str
        Its dotted name.

    Returns
    -------
    list of str
        One line per offence.
    """
    docstring = cls.__dict__.get("__doc__")
    if issubclass(cls, pydantic.BaseModel):
        problems = [] if docstring else [f"{where}: no docstring"]
        for name, field in cls.__pydantic_fields__.items():
            if name in cls.__annotations__ and not field.description:
                problems.append(f"{where}.{name}: field without description")
    elif issubclass(cls, enum.Enum):
        problems = [] if docstring else [f"{where}: no docstring"]
    else:
        constructor = cls.__dict__.get("__init__") or cls.__dict__.get("__new__")
        if constructor is None:
            problems = [] if docstring else [f"{where}: no docstring"]
        else:
            generated = dataclasses.is_dataclass(cls) or (issubclass(cls, tuple) and hasattr(cls, "_fields"))
            sections = ("Parameters", "Attributes") if generated else ("Parameters",)
            problems = parameter_problems(inspect.unwrap(constructor), docstring, where, sections)
    for name, member in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(member, property):
            if member.fget is not None and not member.fget.__doc__:
                problems.append(f"{where}.{name}: no docstring")
            continue
        if isinstance(member, staticmethod | classmethod):
            member = member.__func__
        member = unwrap(member)
        # A function a library sets on the class (pydantic's model_post_init) is the library's.
        if isinstance(member, types.FunctionType) and member.__module__ == cls.__module__:
            problems.extend(parameter_problems(member, member.__doc__, f"{where}.{name}"))
    return problems


def module_problems(module_name: str, commands: set[object]) -> list[str]:
    """Every offence of one module's public functions and classes.

    Parameters
    ----------
    module_name : str
        The dotted name of a module of mlflc.
    commands : set
        The typer command functions, which need a docstring but no Parameters section.

    Returns
    -------
    list of str
        One line per offence, each starting with the object's dotted name.
    """
    module = importlib.import_module(module_name)
    problems = []
    for name, obj in vars(module).items():
        if name.startswith("_"):
            continue
        function = unwrap(obj)
        if getattr(function, "__module__", None) != module_name:
            continue
        where = f"{module_name}.{name}"
        if inspect.isclass(function):
            problems.extend(class_problems(function, where))
        elif isinstance(function, types.FunctionType):
            if function in commands:
                if not function.__doc__:
                    problems.append(f"{where}: no docstring")
            else:
                problems.extend(parameter_problems(function, function.__doc__, where))
    return problems


def all_problems() -> list[str]:
    """The offences of every module of mlflc.

    Returns
    -------
    list of str
        One line per offence.
    """
    commands = typer_commands()
    problems = []
    for name in module_names():
        problems.extend(module_problems(name, commands))
    return problems


def test_docstrings_document_every_parameter():
    problems = all_problems()
    assert not problems, f"{len(problems)} docstrings to fix:\n" + "\n".join(problems)


def undocumented_example(alpha, beta):
    return alpha + beta


def half_documented_example(alpha, *args, **kwargs):
    """Add.

    Parameters
    ----------
    alpha : float
        A number.
    gamma : float
        Not in the signature.
    **kwargs
        Keywords.
    """
    return alpha


def fully_documented_example(alpha, *args, **kwargs):
    """Add.

    Parameters
    ----------
    alpha : float
        A number.
    *args
        More numbers.
    **kwargs
        Keywords.
    """
    return alpha


@pytest.mark.parametrize(
    ("function", "expected"),
    [
        (undocumented_example, ["undocumented_example: no docstring"]),
        (
            half_documented_example,
            [
                "half_documented_example: Parameters lacks *args",
                "half_documented_example: Parameters names gamma, not in the signature",
            ],
        ),
        (fully_documented_example, []),
    ],
)
def test_the_check_finds_what_is_wrong(function, expected):
    assert parameter_problems(function, function.__doc__, function.__name__) == expected


def test_a_compiled_function_is_checked_through_its_python_function():
    compiled = numba.njit(undocumented_example)  # not called: nothing compiles
    assert unwrap(compiled) is undocumented_example


@dataclasses.dataclass
class HalfDocumentedRecord:
    """A record.

    Attributes
    ----------
    alpha : float
        A number.
    """

    alpha: float
    beta: float


class UndescribedModel(pydantic.BaseModel):
    """A model."""

    alpha: float = pydantic.Field(description="a number")
    beta: float = 0.0


def test_the_check_finds_undocumented_fields_and_attributes():
    assert class_problems(HalfDocumentedRecord, "HalfDocumentedRecord") == [
        "HalfDocumentedRecord: Parameters or Attributes lacks beta"
    ]
    assert class_problems(UndescribedModel, "UndescribedModel") == ["UndescribedModel.beta: field without description"]
