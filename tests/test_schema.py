"""The case schema (pynet/schema.py) is the one table of the namelist keys:
the doc's tables are its tables, the Fortran reader has its keys, defaults
and ranges, the Python option classes its fields; and a key added to the
table reaches the generated Fortran with no other edit.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import f90nml
import numpy as np
import pytest

import pynet
from pynet import schema

REPO = Path(__file__).resolve().parent.parent
GENERATOR = REPO / "fortran" / "io" / "generate_case_keys.py"


def doc_tables() -> dict[str, str]:
    """group -> the key table under its `## &group` heading in docs/namelist.md."""
    tables, group, rows = {}, None, []
    for line in (REPO / "docs" / "namelist.md").read_text(encoding="utf-8").splitlines():
        heading = re.match(r"## `&(\w+)`", line)
        if heading or line.startswith("## "):
            group = heading.group(1) if heading else None
            continue
        if group and line.startswith("|"):
            rows.append(line)
        elif rows:
            tables[group] = "\n".join(rows) + "\n"
            rows = []
    return tables


def test_the_doc_tables_are_the_schema_tables():
    tables = doc_tables()
    assert list(tables) == [g.name for g in schema.GROUPS]
    for group in schema.GROUPS:
        assert tables[group.name] == schema.markdown_table(group.name), group.name


def _mesh(folder: Path) -> str:
    mesh = pynet.Mesh(position=np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), element_nodes=np.array([[0, 1]]),
                      rest_length=np.array([1.0]), diameter=np.array([1e-3]))
    pynet.write_mesh(mesh, folder / "mesh.nc")
    return "mesh.nc"


def test_the_fortran_reader_has_the_schema_keys_and_defaults(tmp_path):
    """A namelist naming only its mesh file: the effective namelist the
    Fortran reader returns holds every key of the table, at its default."""
    (tmp_path / "case.nml").write_text(f"&mesh\n    file = '{_mesh(tmp_path)}'\n/\n")
    effective = f90nml.reads(pynet._core.check_case(tmp_path / "case.nml"))
    assert list(effective) == [g.name for g in schema.GROUPS]
    for group in schema.GROUPS:
        given = dict(effective[group.name])
        expected = [k.name for k in group.keys if not k.per_trigger]  # no trigger: none written
        assert list(given) == expected, group.name
        for key in group.keys:
            if key.per_trigger or key.default is None:
                continue
            value = given[key.name]
            if key.name == "stress_coefficients":
                # all zero is the linear law in the modulus: the law in effect is written
                assert tuple(value) == (schema.key("tether", "modulus").default, 0.0, 0.0, 0.0)
            elif key.length:
                assert tuple(value) == key.default, key.name
            else:
                assert value == key.default and type(value) is type(key.default), key.name


def _just_outside(key) -> object:
    """A value just outside a key's range (the generator's forms)."""
    one_sided = re.fullmatch(r"(>=|>)\s*(\S+)", key.range)
    if one_sided:
        bound = float(one_sided.group(2))
        value = bound if one_sided.group(1) == ">" else bound - 1.0
    else:
        left, low, high, right = re.fullmatch(r"([\[(])\s*([^,]+),\s*([^\])]+)([\])])", key.range).groups()
        value = float(low) if left == "(" else float(high)
    return int(value) if key.type == "integer" else value


CHECKED = [(group.name, key) for group in schema.GROUPS for key in group.keys
           if key.checked and key.range and not key.length and key.type in ("real", "integer")]


@pytest.mark.parametrize("group, key", CHECKED, ids=[f"{g}.{k.name}" for g, k in CHECKED])
def test_the_fortran_reader_refuses_outside_the_schema_range(tmp_path, group, key):
    mesh = _mesh(tmp_path)
    value = _just_outside(key)
    text = f"&mesh\n    file = '{mesh}'\n/\n"
    text += f"&{group}\n    {key.name} = {value!r}\n/\n" if group != "mesh" else ""
    (tmp_path / "case.nml").write_text(text)
    with pytest.raises(pynet.InputError) as info:
        pynet._core.check_case(tmp_path / "case.nml")
    message = str(info.value)
    assert message.startswith(f"{group}: {key.name} must be "), message
    assert key.range in message, message


def test_the_python_option_classes_are_the_schema_groups():
    for cls, name in ((pynet.Scene, "scene"), (pynet.Solver, "solver"), (pynet.Output, "output"),
                      (pynet.Contact, "contact")):
        fields = dataclasses.fields(cls)
        keys = schema.group(name).keys
        assert [f.name for f in fields] == [k.name for k in keys], name
        made = cls()
        for key in keys:
            assert getattr(made, key.name) == key.default, (name, key.name)
    assert pynet.case.METHODS == schema.key("solver", "method").choices


def test_the_python_material_defaults_are_the_tether_defaults():
    """pynet.Material's defaults (it also sizes nets) are &tether's, taken from the table."""
    material = pynet.Material()
    for name in ("density", "modulus", "damping_ratio"):
        assert getattr(material, name) == schema.key("tether", name).default, name


def _load_generator():
    spec = importlib.util.spec_from_file_location("generate_case_keys", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_new_solver_key_and_a_new_scene_key_need_only_the_table(tmp_path):
    """The worked example of docs/architecture.md: one new Key in &solver and
    one in &scene; the generated module declares, reads, checks and writes
    them, and compiles with the io layer's modules."""
    generator = _load_generator()
    table = generator.load_schema(REPO / "pynet" / "schema.py")
    new_keys = {"solver": table.Key("jacobian_age", "integer", 5, "-", ">= 1", meaning="steps a Jacobian is kept"),
                "scene": table.Key("solar_pressure", "real", 4.56e-6, "Pa", ">= 0", meaning="radiation pressure")}
    table.GROUPS = tuple(dataclasses.replace(g, keys=g.keys + ((new_keys[g.name],) if g.name in new_keys else ()))
                         for g in table.GROUPS)
    text = generator.generate(table)
    assert "integer :: jacobian_age = 5" in text
    assert "real(dp) :: solar_pressure = 4.56e-06_dp" in text
    assert re.search(r"namelist /solver/ [^\n]*(&\n\s*&[^\n]*)*jacobian_age", text)
    assert 'solver: jacobian_age must be >= 1, got "' in text
    assert 'scene: solar_pressure must be >= 0 and finite [Pa], got "' in text
    assert 'key_int("jacobian_age", g%jacobian_age)' in text
    assert 'key_real("solar_pressure", g%solar_pressure)' in text
    source = tmp_path / "pynet_case_keys.f90"
    source.write_text(text)
    sources = [REPO / "fortran" / "core" / f"{name}.f90" for name in ("pynet_kinds", "pynet_error", "pynet_text")]
    sources += [REPO / "fortran" / "io" / "pynet_namelist_text.f90", source]
    result = subprocess.run(["gfortran", "-std=f2008", "-fsyntax-only", *map(str, sources)], cwd=tmp_path,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_the_generator_writes_what_the_build_compiled(tmp_path):
    """The committed generator run on the committed schema gives a module
    holding every key (the build runs the same command)."""
    output = tmp_path / "keys.f90"
    subprocess.run([sys.executable, str(GENERATOR), str(REPO / "pynet" / "schema.py"), str(output)], check=True)
    text = output.read_text()
    for group in schema.GROUPS:
        assert f"type :: {group.name}_keys" in text
        for key in group.keys:
            assert f":: {key.name}" in text, key.name
