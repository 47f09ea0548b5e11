"""The one declaration of every stored variable (mlflc.schema) and the kernel's computed layouts.

The layouts of the kernel's flat arrays (state, accumulators, held Lemma 3 terms) must cover
their arrays slot by slot with no overlap, and each of the kernel's offset constants must be the
slot of its name. The record and step buffers the kernel fills must be the registry's, by name,
and a written ``result.h5`` must hold exactly the registry's variables, with their units, dims and
dtypes, and nothing else beside the coordinates and the metrics.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from conftest import FIG09
from mlflc import kernel, lemma3, metrics, recording, schema, simulation
from mlflc.config import load_config
from mlflc.metrics import BY_NAME as METRICS
from plot_helpers import make_run

LAYOUTS = [
    pytest.param(kernel, kernel.STATE, "ST_", kernel.N_STATE, id="kernel state"),
    pytest.param(metrics, metrics.ACCUMULATORS, "ACC_", metrics.N_ACC, id="metric accumulators"),
    pytest.param(lemma3, lemma3.LEMMA, "L_", lemma3.LEMMA.size, id="held Lemma 3 terms"),
]


@pytest.mark.parametrize(("module", "layout", "prefix", "size"), LAYOUTS)
def test_each_layout_covers_its_array_without_overlap(module, layout, prefix, size):
    covered = np.zeros(size, dtype=int)
    for name in layout.names():
        covered[layout.slice(name)] += 1
    assert (covered == 1).all(), f"slots covered {covered.min()}-{covered.max()} times"
    assert layout.size == size
    constants = {name: value for name, value in vars(module).items() if name.startswith(prefix) and name.isupper()}
    expected = {prefix + slot.upper(): layout.offset(slot) for slot in layout.names()}
    assert constants == expected


def test_the_arrays_the_kernel_gets_have_the_layouts_sizes():
    inputs = simulation.kernel_inputs(load_config(FIG09))
    assert simulation.initial_state(inputs).shape == (kernel.STATE.size,)
    assert metrics.new_accumulators().shape == (metrics.ACCUMULATORS.size,)
    state = simulation.initial_state(inputs)
    assert (state[kernel.STATE.slice("y")] == inputs.y0).all()


def test_the_held_lemma3_tuple_is_packed_in_the_layouts_order():
    packed = recording.lemma_record.py_func(0.5, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0), (10.0, 11.0, 12.0))
    layout = lemma3.LEMMA
    assert len(packed) == layout.size
    assert packed[layout.slice("g_lower")] == (0.5,)
    assert packed[layout.slice("drift")] == (1.0, 2.0, 3.0)
    assert packed[layout.slice("needed")] == (4.0, 5.0, 6.0)
    assert packed[layout.slice("margin")] == (7.0, 8.0, 9.0)
    assert packed[layout.slice("inside")] == (10.0, 11.0, 12.0)


def test_a_layout_refuses_a_slot_without_width():
    with pytest.raises(ValueError, match="positive integers"):
        schema.Slots(y=6, nothing=0)
    with pytest.raises(ValueError, match="positive integers"):
        schema.Slots(half=0.5)


def test_the_kernels_buffer_positions_are_the_registrys():
    recorded = {(v.group, v.name): i for i, v in enumerate(schema.RECORDED)}
    constants = {name: value for name, value in vars(recording).items() if name.startswith("R_") and name.isupper()}
    assert sorted(constants.values()) == list(range(len(schema.RECORDED))), "a recorded series has no R_ constant"
    for constant, position in constants.items():
        group, name = next(key for key, i in recorded.items() if i == position)
        assert constant == "R_" + name.upper(), (constant, group, name)
    steps = {name: value for name, value in vars(recording).items() if name.startswith("S_") and name.isupper()}
    assert steps == {"S_" + v.name.upper(): i for i, v in enumerate(schema.STEP_RECORDED)}
    rows = 5
    for variable, buffer in zip(schema.RECORDED, simulation.record_buffers(rows), strict=True):
        assert buffer.shape == (rows, *variable.trailing_shape), variable.name
    for variable, buffer in zip(schema.STEP_RECORDED, simulation.step_buffers(rows), strict=True):
        assert buffer.shape == (rows, *variable.trailing_shape), variable.name


def test_the_series_names_are_unique_across_the_record():
    # The kernel's chunks and the run in memory key the series and Lemma 3's by name alone.
    names = [v.name for v in schema.RECORDED]
    assert len(names) == len(set(names))


def test_every_variable_declares_known_dimensions_units_and_a_source():
    for variable in schema.VARIABLES:
        assert variable.group in schema.GROUPS and variable.source in schema.SOURCES, variable
        assert variable.units and variable.long_name, variable
        rows = [d for d in variable.dims if d in schema.ROW_DIMENSIONS]
        assert rows == ([variable.dims[0]] if variable.group != "design" else []), variable
        assert all(d in schema.COORDINATES for d in variable.dims if d not in schema.ROW_DIMENSIONS), variable
        np.dtype(variable.dtype)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    run_dir = make_run(tmp_path_factory.mktemp("schema"), FIG09, "simulation.duration=0.6", "expect=[]")
    with h5py.File(run_dir / "result.h5") as f:
        found = []

        def note_dataset(path, item):
            if isinstance(item, h5py.Dataset):
                found.append(path)  # returns None: visititems goes on

        f.visititems(note_dataset)
        yield f, set(found)


@pytest.mark.end_to_end
def test_a_run_file_holds_exactly_the_registrys_variables(written):
    f, found = written
    declared = {v.path: v for v in schema.VARIABLES}
    coordinates = {
        path
        for path in found
        if path.rsplit("/", 1)[-1] in (*schema.COORDINATES, *schema.ROW_DIMENSIONS) and f[path].is_scale
    } - set(declared)
    measured = {path for path in found if path.startswith("metrics/")}
    assert {path.removeprefix("metrics/") for path in measured} == set(METRICS)
    stored = set(found) - coordinates - measured
    assert stored == set(declared), (sorted(stored - set(declared)), sorted(set(declared) - stored))
    for path, variable in declared.items():
        ds = f[path]
        assert ds.attrs["units"] == variable.units, path
        assert ds.attrs["long_name"] == variable.long_name, path
        assert ds.dtype == np.dtype(variable.dtype), path
        if ds.is_scale:  # /time is its own dimension
            assert variable.dims == (variable.name,), path
        else:
            scales = [ds.dims[axis][0].name.rsplit("/", 1)[-1] for axis in range(ds.ndim)]
            assert scales == list(variable.dims), path
        assert ds.shape[1 if variable.group != "design" else 0 :] == variable.trailing_shape, path


@pytest.mark.end_to_end
def test_the_run_in_memory_has_every_series_of_the_registry():
    result = simulation.simulate(load_config(FIG09, ["simulation.duration=0.3"]))
    n = result.time.shape[0]
    for name, variable in schema.SERIES.items():
        assert getattr(result, name).shape == (n, *variable.trailing_shape), name
    assert set(result.stability) == set(schema.STABILITY)
    assert set(result.steps) == set(schema.STEPS)
    assert set(result.design) == set(schema.DESIGN)
