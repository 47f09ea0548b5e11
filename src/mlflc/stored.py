"""Reading what an mlflc file stores, checked: the one place where readers of run, sweep and
stability files compare a dataset with what its writer writes.

A dataset is accepted only as written: its dtype (floating point, integer or text), its shape,
and its values (finite, within :data:`LARGEST_VALUE`, or one of a set of codes, as the layout
says). Anything else is damage and is refused with one line that names the file and the
dataset, before the caller draws, prints or runs anything from the file.
"""

from __future__ import annotations

import json
from typing import NoReturn

import numpy as np

#: Largest magnitude of a bounded value: the difference of two such values, and a figure's ranges and
#: transforms of them, stay finite (1e308 does not). A walk's states come nowhere near it before it falls.
LARGEST_VALUE = 1e300
#: Dtype kinds by the name a layout gives them.
KINDS = {"float": "f", "integer": "iu", "number": "fiu", "text": "OSU"}


class StoredFile:
    """An open HDF5 file and how to refuse what it holds.

    Parameters
    ----------
    f : h5py.File
        The open file.
    source : str or Path
        Its path, for messages.
    error : type of Exception
        Raised for damage (the reader's own error, which the command line turns into exit 2).
    what : str
        What the file is, for messages: ``run``, ``sweep``, ``stability``.
    """

    def __init__(self, f, source, error: type[Exception], what: str):
        self.f = f
        self.source = source
        self.error = error
        self.what = what

    def fail(self, problem: str) -> NoReturn:
        """Raise the reader's error: ``<file>: damaged <what> file (<problem>)``.

        Parameters
        ----------
        problem : str
            What is wrong, naming the dataset or attribute.

        Raises
        ------
        Exception
            Always: the reader's ``error``.
        """
        raise self.error(f"{self.source}: damaged {self.what} file ({problem})")

    def has(self, name: str) -> bool:
        """Whether the file holds a group or dataset at ``name``.

        Parameters
        ----------
        name : str
            Its path in the file.
        """
        return name in self.f

    def array(
        self,
        name: str,
        shape: tuple,
        kind: str = "float",
        *,
        nan: bool = False,
        inf: bool = False,
        bounded: bool = True,
        codes=None,
        unchecked_last_row: bool = False,
    ) -> np.ndarray:
        """The dataset ``name``, read whole after its dtype and shape are checked, then its values.

        Parameters
        ----------
        name : str
            Path of the dataset in the file.
        shape : tuple of int or None
            The expected shape; None where any size is right.
        kind : {"float", "integer", "number", "text"}
            The dtype the writer writes. Text is returned as an object array of str.
        nan, inf : bool
            Whether NaN and infinite values are allowed (floating point only).
        bounded : bool
            Whether finite values must lie within ±:data:`LARGEST_VALUE`.
        codes : sequence of int, optional
            The only values allowed (codes, or the 0 and 1 of a flag).
        unchecked_last_row : bool
            Leave the last row's values unchecked (a diverged run stores its non-finite state there).

        Returns
        -------
        ndarray
        """
        import h5py

        ds = self.f.get(name)
        if not isinstance(ds, h5py.Dataset):
            self.fail(f"no /{name}" if ds is None else f"/{name} is not a dataset")
        kinds = KINDS[kind]
        if ds.dtype.kind not in kinds or (ds.dtype.kind == "O" and h5py.check_string_dtype(ds.dtype) is None):
            self.fail(f"/{name} is {ds.dtype}, expected {kind}")
        if len(ds.shape) != len(shape) or any(want is not None and got != want for got, want in zip(ds.shape, shape)):
            expected = (
                "(" + ", ".join("n" if want is None else str(want) for want in shape) + ("," * (len(shape) == 1)) + ")"
            )
            self.fail(f"/{name} has shape {ds.shape}, expected {expected if shape else 'a scalar'}")
        try:
            data = ds[()]
        except (OSError, ValueError, TypeError) as exc:  # HDF5 cannot read a damaged block
            self.fail(f"/{name} cannot be read: {exc}")
        if kind == "text":
            return np.array(
                [v.decode(errors="replace") if isinstance(v, bytes) else str(v) for v in np.ravel(data)], dtype=object
            ).reshape(np.shape(data))
        data = np.asarray(data)
        checked = data[:-1] if unchecked_last_row and data.ndim and data.shape[0] else data
        if codes is not None:
            unknown = checked[~np.isin(checked, list(codes))]
            if unknown.size:
                self.fail(f"/{name} holds {unknown.flat[0].item()!r}, not one of {', '.join(str(c) for c in codes)}")
        if data.dtype.kind == "f":
            self._check_floats(name, checked, nan, inf, bounded)
        return data

    def _check_floats(self, name: str, values: np.ndarray, nan: bool, inf: bool, bounded: bool) -> None:
        if not nan and np.isnan(values).any():
            self.fail(f"/{name} holds NaN")
        if not inf and np.isinf(values).any():
            self.fail(f"/{name} holds an infinite value")
        if bounded:
            finite = values[np.isfinite(values)]
            if finite.size and np.abs(finite).max() > LARGEST_VALUE:
                self.fail(f"/{name} holds {finite[np.argmax(np.abs(finite))]:.3g}, beyond ±{LARGEST_VALUE:g}")

    def _attribute(self, name: str, of: str | None):
        """The attribute ``name`` of the root (or of the dataset ``of``) and how a message names it."""
        where = f"root attribute {name!r}" if of is None else f"attribute {name!r} of /{of}"
        attrs = self.f.attrs if of is None else self.f[of].attrs
        if name not in attrs:
            self.fail(f"no {where}")
        return attrs[name], where

    def text(self, name: str, choices=None, of: str | None = None) -> str:
        """The attribute ``name`` (of the root, or of the dataset ``of``) as text, one of ``choices`` when given.

        Parameters
        ----------
        name : str
            The attribute.
        choices : sequence of str, optional
            The only values allowed.
        of : str, optional
            The dataset that holds the attribute; None for the root.
        """
        value, where = self._attribute(name, of)
        if isinstance(value, bytes):
            value = value.decode(errors="replace")
        if not isinstance(value, str):
            self.fail(f"{where} is not text")
        if choices is not None and value not in choices:
            self.fail(f"{where} is {value[:80]!r}, not one of {', '.join(choices)}")
        return value

    def experiment(self, fallback_name: str) -> tuple:
        """The stored experiment (root attribute ``config_yaml``) and its text: ``(Experiment, str)``.

        Parameters
        ----------
        fallback_name : str
            Names the experiment if the text has no name (as the file name names an experiment file).
        """
        import yaml

        from .config import ConfigError, experiment_from_data

        text = self.text("config_yaml")
        try:
            return experiment_from_data(yaml.safe_load(text), str(self.source), fallback_name), text
        except (ConfigError, yaml.YAMLError) as exc:
            problem = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            self.fail(f"its stored experiment (root attribute 'config_yaml') cannot be read: {problem}")

    def json(self, name: str):
        """The root attribute ``name``, parsed as JSON.

        Parameters
        ----------
        name : str
            The attribute.
        """
        try:
            return json.loads(self.text(name))
        except ValueError:
            self.fail(f"root attribute {name!r} is not JSON")

    def integer(self, name: str, low: int = 0, of: str | None = None) -> int:
        """The attribute ``name`` (of the root, or of the dataset ``of``) as an integer of at least ``low``.

        Parameters
        ----------
        name : str
            The attribute.
        low : int, optional
            The smallest value allowed.
        of : str, optional
            The dataset that holds the attribute; None for the root.
        """
        value, where = self._attribute(name, of)
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < low:
            self.fail(f"{where} is {value!r}, expected an integer >= {low}")
        return int(value)

    def integers(self, name: str, low: int = 0) -> tuple[int, ...]:
        """The root attribute ``name``, a list of integers of at least ``low``.

        Parameters
        ----------
        name : str
            The attribute.
        low : int, optional
            The smallest value allowed.
        """
        value, where = self._attribute(name, None)
        value = np.asarray(value)
        if value.ndim != 1 or (value.size and value.dtype.kind not in "iu") or (value < low).any():
            self.fail(f"{where} is not a list of integers >= {low}")
        return tuple(int(v) for v in value)

    def numbers(self, name: str, size: int | None = None, of: str | None = None) -> np.ndarray:
        """The attribute ``name`` (of the root, or of the dataset ``of``): finite numbers within
        ±:data:`LARGEST_VALUE`, as floats.

        Parameters
        ----------
        name : str
            The attribute.
        size : int, optional
            How many numbers; None for a single number, returned as a 0-d array.
        of : str, optional
            The dataset that holds the attribute; None for the root.
        """
        value, where = self._attribute(name, of)
        value = np.asarray(value)
        if value.dtype.kind not in "fiu" or value.shape != (() if size is None else (size,)):
            self.fail(f"{where} is not {'a number' if size is None else f'a list of {size} numbers'}")
        if not np.isfinite(value).all() or (np.abs(value) > LARGEST_VALUE).any():
            self.fail(f"{where} is not finite")
        return value.astype(float)
