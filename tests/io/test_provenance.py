"""The provenance record (summary.json) of every output folder."""

from photolattice._shared import blas
from photolattice._version import __version__
from photolattice.io.provenance import provenance


def test_the_record_carries_the_versions_parameters_and_the_blas_kernels(tmp_path):
    source = tmp_path / "input.txt"
    source.write_text("abc")
    record = provenance("simulate", {"packing": "dense"}, inputs=[source], results={"x": 1})
    assert record["photolattice_version"] == __version__
    assert record["parameters"] == {"packing": "dense"} and record["results"] == {"x": 1}
    # SHA-256 of "abc"
    assert record["inputs"][str(source)] == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    # The lattice's paths depend on the BLAS kernel: recorded as found in the process.
    assert record["openblas_kernels"] == blas.openblas_kernels()
