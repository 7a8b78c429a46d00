"""Code injection through robot descriptions, configurations, metadata and export prefixes.

Every string a user gives can reach generated C (comments and strings of prm_config.h and
prm_params.h) and the model's metadata. The readers refuse names outside the documented
character sets (docs/robots.md, "Names"), naming the file and the key; the emitters escape
every text anyway (prm_sync.names.c_comment, c_string), which is checked here by feeding them
what the readers refuse. The metadata is JSON, read and checked (prm_sync.library.read_meta).
A canary (a name that closes the comment of prm_config.h and defines a constructor creating
a file) is compiled into a model, loaded with Model, and built into a program from the export
kit: the file must never appear, and the name must come back exactly, as data.

Needs a C compiler (cc); the end-to-end test needs casadi and compiles one model (~10 s).
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import shutil
import subprocess
import tomllib
from pathlib import Path
from urllib.parse import unquote

import pytest

from prm_sync import config
from prm_sync import export as kit_export
from prm_sync.cli import main as cli
from prm_sync.config import ConfigError
from prm_sync.errors import LibraryError
from prm_sync.library import Library, builtin, builtin_meta, meta_from_dict, read_meta
from prm_sync.names import RULES, c_comment, c_string, problem

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "examples" / "robots"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror"]
#: C99 promises string literals of 4095 characters only; the 10000-character hostile name is
#: exact in a compiler without that limit (gcc, clang) but draws -Woverlength-strings.
LONG_OK = ["-Wno-overlength-strings"]

#: What an attacker tries: comment and string delimiters, line splices, preprocessor lines,
#: trigraphs, format directives, control and non-ASCII characters, a very long string.
HOSTILE = [
    '"', "'", "*/", "/*", '"""', "'''", "\n", "\r\n", "\\", "\\\n", "\x00", "a\x00b", "\t",
    "\x7f", "\u00e9", "\u202e", "\U0001f916", "x" * 10_000, "%", "%s%n%x", "??/", "??=define",
    "*??/\n/", "#define PRM_N_X 9", "*/\n#define PRM_N_X 9\n/*", "a */ int evil; /* b",
    "*/ #error injected /*", "`$(touch pwned)`", "", " ", "-", "*", "/", "?", "??",
]
#: Hostile-looking but inside the documented sets: accepted, and emitted exactly.
ACCEPTED = {
    "name": ["3-RPS (rev. 2) + x_y.z", "x)(", "a" * 64],
    "coordinates[0].unit": ["m/s^2 * kg", "*", "/", "m*s/", "", " - . ^"],
    "limbs[1].name": ["_", "0", "B2_left", "a" * 32],
}


def need_cc() -> str:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("platform: no C compiler")
    return cc


def run(cmd: list, **kw) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], capture_output=True, **kw)
    assert res.returncode == 0, (cmd, res.stdout[-2000:], res.stderr[-3000:])
    return res


def c_hex_program(strings: list[str]) -> str:
    """A C program printing the bytes of each string literal as hex, one line each."""
    arrays = "".join(f"static const char s{i}[] = {c_string(s)};\n" for i, s in enumerate(strings))
    calls = "".join(f"    put(s{i}, sizeof s{i} - 1);\n" for i in range(len(strings)))
    return ("#include <stdio.h>\n" + arrays
            + "static void put(const char *s, size_t n)\n{\n    size_t i;\n"
            "    for (i = 0; i < n; ++i) printf(\"%02x\", (unsigned char)s[i]);\n"
            "    printf(\"\\n\");\n}\nint main(void)\n{\n" + calls + "    return 0;\n}\n")


# -- the escapers, directly ---------------------------------------------------------------------

def test_c_comment_output_cannot_leave_the_comment() -> None:
    for s in HOSTILE + [v for vs in ACCEPTED.values() for v in vs]:
        e = c_comment(s)
        assert all(0x20 <= ord(c) < 0x7F for c in e), repr(s)
        for bad in ("*/", "/*", "??", "\\", "\n"):
            assert bad not in e, (s, e)
        assert not e.startswith(("*", "/")) and not e.endswith(("*", "/")), (s, e)
        assert unquote(e) == s  # nothing lost: %XX reads back


def test_c_comment_compiles_in_every_context(tmp_path: Path) -> None:
    cc = need_cc()
    lines = ["#include <stddef.h>"]
    for i, s in enumerate(HOSTILE):
        e = c_comment(s)
        # Tight and spaced delimiters, and a comment continued on the next line.
        lines += [f"/*{e}*/ static const int a{i} = {i};", f"/* {e} */",
                  f"/* x\n * {e}\n * {e}*/ static const int b{i} = {i};"]
    uses = " + ".join(f"a{i} + b{i}" for i in range(len(HOSTILE)))
    lines.append(f"int total(void);\nint total(void) {{ return {uses}; }}")
    src = tmp_path / "comments.c"
    src.write_text("\n".join(lines) + "\n")
    run([cc, *STRICT, "-Wcomment", "-Wtrigraphs", "-fsyntax-only", src])


def test_c_string_value_is_exactly_the_text(tmp_path: Path) -> None:
    cc = need_cc()
    strings = HOSTILE + ["\u00e9\U0001f916 \\\" ?? %n", "\x01\x1f\x7f\x80"]
    src, exe = tmp_path / "strings.c", tmp_path / "strings"
    src.write_text(c_hex_program(strings))
    run([cc, *STRICT, *LONG_OK, "-Wtrigraphs", "-o", exe, src])
    got = run([exe], text=True).stdout.splitlines()
    assert got == [s.encode("utf-8").hex() for s in strings]


def test_name_rules_refuse_what_the_docs_say() -> None:
    for kind in RULES:
        for bad in ("\x00", "\n", '"', "\\", "*/", "\u00e9", "x" * 100, "'"):
            assert problem(kind, bad) is not None, (kind, bad)
        assert problem(kind, 3) is not None
    assert problem("robot", "2RPU-2SPR") is None and problem("robot", "") is not None
    assert problem("coordinate", "alpha") is None and problem("coordinate", "1a") is not None
    assert problem("limb", "12") is None and problem("unit", "") is None
    assert problem("unit", "m/*") is not None


# -- the readers: every string field of a description and of a configuration --------------------

def _3rps() -> dict:
    with (ROBOTS / "3rps.toml").open("rb") as f:
        return tomllib.load(f)


def _set(data: dict, field: str, value: str) -> None:
    if field == "name":
        data["name"] = value
    elif field.startswith("coordinates["):
        k, key = int(field[12]), field.split(".")[1]
        data["coordinates"][k][key] = value
    elif field == "limbs[1].name":
        data["limbs"][1]["name"] = value
    elif field == "pose.define":
        data["pose"]["define"] = {value: "0.1", **data["pose"]["define"]}
    else:
        raise AssertionError(field)


DESCRIPTION_FIELDS = ["name", "coordinates[0].name", "coordinates[0].unit", "limbs[1].name",
                      "pose.define"]


@pytest.fixture(scope="module")
def built():
    """The 3-RPS's configuration, description, base parameters, signatures and kernels."""
    pytest.importorskip("casadi")
    from prm_sync.codegen.generate import build, render

    cfg = config.load(ROBOTS / "3rps_config.toml")
    desc, model, base = build(cfg)
    files, kernels = render(cfg, (desc, model, base))
    from prm_sync.codegen.signatures import signatures

    sigs = tuple(s for s in signatures(desc.n_x, desc.n_q, len(desc.theta_names), base.n_base)
                 if s.name in {k.name.removeprefix("prm_k_") for k in kernels})
    return cfg, desc, base, sigs, kernels


def emitted(built, desc) -> tuple[str, dict]:
    """prm_config.h and the checked metadata of a description (the 3-RPS's kernels)."""
    from prm_sync.codegen.generate import config_header, meta_json

    cfg, _, base, sigs, kernels = built
    text = meta_json(cfg, desc, base, sigs, kernels).replace("@GENERATION_ID@", "0" * 16)
    return config_header(cfg, desc, base), meta_from_dict(json.loads(text), "m.json")


def check_header(tmp: Path, header: str, name: str) -> None:
    """prm_config.h compiles strictly, keeps its sizes, and PRM_ROBOT_NAME is `name`."""
    cc = need_cc()
    (tmp / "prm_config.h").write_text(header)
    src, exe = tmp / "check.c", tmp / "check"
    src.write_text('#include <stdio.h>\n#include "prm_config.h"\nint main(void)\n{\n'
                   "    size_t i;\n    static const char n[] = PRM_ROBOT_NAME;\n"
                   "    printf(\"%d %d %d\\n\", PRM_N_X, PRM_N_Q, PRM_N_THETA);\n"
                   "    for (i = 0; i + 1 < sizeof n; ++i) printf(\"%02x\", (unsigned char)n[i]);"
                   "\n    printf(\"\\n\");\n    return 0;\n}\n")
    run([cc, *STRICT, *LONG_OK, "-Wcomment", "-Wtrigraphs", f"-I{tmp}", "-o", exe, src])
    sizes, got = (run([exe], text=True).stdout.splitlines() + [""])[:2]
    assert sizes == "3 3 28", sizes
    assert got == name.encode().hex()


def check_accepted(built, tmp: Path, desc, field: str, value: str) -> None:
    """An accepted name is in prm_config.h (compiled) and the metadata exactly as given."""
    header, meta = emitted(built, desc)
    check_header(tmp, header, desc.name)
    assert meta.ROBOT == desc.name
    assert meta.TASK_COORDINATES == desc.coordinate_names
    assert meta.COORDINATE_UNITS == tuple(c.unit for c in desc.coordinates)
    assert meta.LIMB_NAMES == tuple(limb.name for limb in desc.limbs)
    assert meta.THETA_NAMES == desc.theta_names
    got = {"name": meta.ROBOT, "coordinates[0].unit": meta.COORDINATE_UNITS[0],
           "limbs[1].name": meta.LIMB_NAMES[1]}.get(field, value)
    assert got == value


@pytest.mark.parametrize("field", DESCRIPTION_FIELDS)
def test_description_fields_refuse_or_emit_exactly(built, field: str, tmp_path: Path) -> None:
    """Each hostile value is refused naming file and key, or emitted exactly as data."""
    from prm_sync.codegen.description import DescriptionError, from_dict

    key = f"field '{field}'"
    accepted = []
    for value in HOSTILE + ACCEPTED.get(field, []):
        data = copy.deepcopy(_3rps())
        _set(data, field, value)
        try:
            desc = from_dict(data, "hostile.toml")
        except DescriptionError as exc:
            message = str(exc)
            assert message.startswith("hostile.toml: ") and key in message, (value, message)
            assert len(message) < 600  # a 10k-character value is not echoed whole
            assert value not in ACCEPTED.get(field, []), (value, message)
            continue
        accepted.append(value)
        check_accepted(built, tmp_path, desc, field, value)
    # What the documented sets allow of the hostile list, and nothing else.
    want = {"name": [], "coordinates[0].name": [], "pose.define": [], "limbs[1].name": [],
            "coordinates[0].unit": ["", " ", "-", "*", "/"]}[field]
    assert accepted == want + ACCEPTED.get(field, []), accepted


def test_emitters_escape_what_the_readers_would_refuse(built, tmp_path: Path) -> None:
    """Defence in depth: a description made without the reader, every name hostile."""
    _, desc, *_ = built
    for value in HOSTILE:
        limbs = tuple(dataclasses.replace(
            limb, name=f"{value}{k}",
            bodies=tuple(dataclasses.replace(b, name=f"{b.name}{value}") for b in limb.bodies))
            for k, limb in enumerate(desc.limbs))
        coords = tuple(dataclasses.replace(c, unit=value) for c in desc.coordinates)
        bad = dataclasses.replace(desc, name=value, coordinates=coords, limbs=limbs)
        header, meta = emitted(built, bad)
        check_header(tmp_path, header, value)
        assert meta.ROBOT == value and meta.COORDINATE_UNITS == (value,) * 3
        assert meta.THETA_NAMES == bad.theta_names


def toml_str(value: str) -> str:
    """A TOML basic string of any text (control characters escaped, the rest as it is)."""
    body = "".join(f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F or c in '"\\'
                   else c for c in value)
    return f'"{body}"'


def _config_data(tmp: Path) -> dict:
    shutil.copy(ROBOTS / "3rps.toml", tmp / "3rps.toml")
    with (ROBOTS / "3rps_config.toml").open("rb") as f:
        data = tomllib.load(f)
    data["description"] = str(tmp / "3rps.toml")
    return data


CONFIG_FIELDS = ["description", "controller.variant", "controller.epsddot",
                 "controller.parameters", "controller.smc_norm", "simulation.disturbance_space"]


@pytest.mark.parametrize("field", CONFIG_FIELDS)
def test_configuration_reader_refuses_hostile_strings(tmp_path: Path, field: str) -> None:
    for value in HOSTILE:
        data = _config_data(tmp_path)
        section, _, key = field.rpartition(".")
        (data[section] if section else data)[key] = value
        with pytest.raises(ConfigError) as exc:
            config.from_dict(data, str(tmp_path / "cfg.toml"))
        message = str(exc.value)
        assert f"{tmp_path / 'cfg.toml'}: " in message and f"[{field}]" in message, message


def test_configuration_reader_checks_the_descriptions_coordinate_names(tmp_path: Path) -> None:
    for value in HOSTILE:
        desc = _3rps()
        desc["coordinates"][0]["name"] = value
        text = (ROBOTS / "3rps.toml").read_text()
        (tmp_path / "d.toml").write_text(text.replace('name = "z"', f"name = {toml_str(value)}"))
        data = _config_data(tmp_path)
        data["description"] = str(tmp_path / "d.toml")
        with pytest.raises(ConfigError) as exc:
            config.from_dict(data, str(tmp_path / "cfg.toml"))
        message = str(exc.value)
        assert "cfg.toml" in message and "d.toml" in message, message
        assert "coordinates[0].name" in message, message


def test_export_escapes_file_and_parameter_names(tmp_path: Path) -> None:
    """prm_params.h with a hostile configuration file name and hostile parameter names."""
    cc = need_cc()
    kit = tmp_path / "kit"
    kit_export.export(kit)
    template = (ROOT / "runtime" / "templates" / "prm_params.h.in").read_text()
    meta = builtin_meta()
    cfg = config.load()
    src = kit / "use.c"
    src.write_text('#include "prm_params.h"\nint main(void)\n{\n'
                   "    prm_controller_params p = PRM_CONTROLLER_PARAMS_INIT;\n"
                   "    prm_real th[PRM_N_THETA] = PRM_THETA_HAT0_INIT;\n"
                   "    return (int)(p.dt * 0.0 + th[0] * 0.0);\n}\n")
    for value in HOSTILE:
        if "/" in value or "\x00" in value:
            continue  # not in a file name
        hostile = dataclasses.replace(
            meta, THETA_NAMES=tuple(value + n for n in meta.THETA_NAMES),
            BASE_NAMES=tuple(n + value for n in meta.BASE_NAMES))
        for parameters in ("standard", "base"):
            c = dataclasses.replace(
                cfg, source=f"/tmp/{value}.toml",
                controller=dataclasses.replace(cfg.controller, parameters=parameters))
            values = kit_export.params_values(c, hostile)
            (kit / "prm_params.h").write_text(kit_export.render(template, values))
            run([cc, *STRICT, "-Wcomment", "-Wtrigraphs", f"-I{kit}", "-fsyntax-only", src])
        assert "\n" not in values["SOURCE"] and "`" not in values["SOURCE"]


# -- the metadata: data, checked ----------------------------------------------------------------

def _meta_data() -> dict:
    return json.loads((ROOT / "generated" / "prm_meta.json").read_text())


@pytest.mark.parametrize("key, value, words", [
    ("N_X", "3", "positive integer"), ("N_X", True, "positive integer"),
    ("N_THETA", 35, "list of 35"), ("GEOMETRY_HASH", "../../../tmp/evil", "matching"),
    ("GENERATION_ID", 0, "string"), ("TASK_COORDINATES", ["z", 1, "b"], "strings"),
    ("HOME", [0.75, "0", 0.0], "finite"), ("BASE_INDEPENDENT", [99] * 18, "indices"),
    ("HAS_ALPHA_MAX", 1, "true or false"), ("OPS", [], "object"),
    ("SIGNATURES", {"jacobian": {"rows": 1}}, "SIGNATURES.jacobian"),
    ("BASE_P", [[0.0] * 36] * 17, "list of 18"), ("EXTRA", 1, "unknown key"),
])
def test_corrupt_metadata_is_refused_naming_the_key(tmp_path: Path, key: str, value,
                                                    words: str) -> None:
    data = _meta_data()
    data[key] = value
    path = tmp_path / "prm_meta.json"
    path.write_text(json.dumps(data))
    with pytest.raises(LibraryError) as exc:
        read_meta(path)
    message = str(exc.value)
    assert str(path) in message and words in message, message
    assert f"'{key}" in message or key == "N_THETA", message


def test_metadata_missing_key_and_non_json(tmp_path: Path) -> None:
    data = _meta_data()
    del data["THETA"]
    (tmp_path / "prm_meta.json").write_text(json.dumps(data))
    with pytest.raises(LibraryError, match="key 'THETA': missing"):
        read_meta(tmp_path)
    for text in ("import os\n", '{"N_X": NaN}', '{"N_X": -Infinity}', "[1, 2]", "\udcff"):
        (tmp_path / "prm_meta.json").write_text(text, errors="surrogateescape")
        with pytest.raises(LibraryError, match="prm_meta.json"):
            read_meta(tmp_path)


def test_metadata_round_trips_and_keeps_tuples() -> None:
    meta = read_meta(ROOT / "generated")
    assert meta == builtin_meta() and meta.N_X == 3 and isinstance(meta.BASE_P[0], tuple)
    assert builtin().signature("mass_matrix")["outputs"] == (("M", (3, 3)),)
    with pytest.raises(dataclasses.FrozenInstanceError):
        meta.N_X = 4  # type: ignore[misc]
    with pytest.raises(TypeError):
        meta.OPS["jacobian"] = 0  # type: ignore[index]


def test_a_library_of_another_generation_is_refused() -> None:
    b = builtin()
    other = dataclasses.replace(b.meta, GENERATION_ID="0123456789abcdef")
    with pytest.raises(LibraryError, match="generation 0123456789abcdef"):
        Library(b.ffi, b.lib, other, "other")


# -- the export prefix ---------------------------------------------------------------------------

REFUSED_PREFIXES = ["prm_k", "prm_k_", "prm_kl", "prm_fc", "PRM", "Prm_x", "prmx", "int",
                    "double", "class", "bool", "test", "all", "cmake_x", "check", "lane", "fk",
                    "n", "tau", "_x", "__x", "x__y", "X_", "a" * 33]


@pytest.mark.parametrize("name", REFUSED_PREFIXES)
def test_colliding_prefixes_are_refused(name: str, tmp_path: Path, capsys) -> None:
    with pytest.raises(kit_export.ExportError, match="--prefix"):
        kit_export.normalize_prefix(name)
    assert cli(["export", str(tmp_path / "k"), "--prefix", name]) == 2
    assert "--prefix" in capsys.readouterr().err
    assert not (tmp_path / "k").exists()


@pytest.mark.parametrize("name", ["prm", "prm_", "x", "w", "left", "R2d2_arm", "a" * 32,
                                  "robot2_"])
def test_accepted_prefixes_rename_without_chains(name: str) -> None:
    prefix = kit_export.normalize_prefix(name)
    headers = {p.name: p.read_text() for p in (ROOT / "runtime" / "c").glob("*.h")}
    headers.update({p.name: p.read_text() for p in (ROOT / "generated").glob("*.h")})
    symbols = kit_export.public_symbols(headers)
    renamed = {prefix + s.removeprefix("prm_") for s in symbols}
    if prefix != "prm_":
        assert not renamed & set(symbols)  # no #define renames a name another one produced
        assert not renamed & kit_export.library_identifiers()


@pytest.mark.parametrize("name", ["left_k", "left_kl", "arm_batch", "a_b_k"])
def test_prefixes_that_twin_another_kit_are_refused(name: str) -> None:
    # left_k_ renames prm_inverse_kinematics to left_k_inverse_kinematics, which the kit of
    # prefix left_ defines for prm_k_inverse_kinematics (found by a review: both linked into
    # one program gave "multiple definition").
    with pytest.raises(kit_export.ExportError, match="could not link into one program"):
        kit_export.normalize_prefix(name)


def test_accepted_prefixes_rename_into_disjoint_names() -> None:
    accepted = ["x", "w", "left", "right", "R2d2_arm", "robot2_", "a_b_c", "left_right"]
    suffixes = kit_export.renamed_suffixes()
    assert "k_inverse_kinematics" in suffixes and "controller_step" in suffixes
    names = {p: {kit_export.normalize_prefix(p) + s for s in suffixes} for p in accepted}
    for a, b in itertools.combinations(accepted, 2):
        assert not names[a] & names[b], (a, b, sorted(names[a] & names[b])[:3])


# -- the canary, end to end ---------------------------------------------------------------------

def canary_name(flag: Path) -> str:
    return ('*/\n#include <stdio.h>\n__attribute__((constructor)) static void canary(void)'
            f' {{ FILE *f = fopen("{flag}", "w"); if (f) fclose(f); }}\n/*')


def test_canary_payload_is_live_unescaped(tmp_path: Path) -> None:
    """Control: written raw into a comment (as before), the canary creates its file."""
    cc = need_cc()
    flag = tmp_path / "canary"
    src, exe = tmp_path / "raw.c", tmp_path / "raw"
    src.write_text(f"/* Robot: {canary_name(flag)} */\nint main(void) {{ return 0; }}\n")
    run([cc, "-std=gnu99", "-o", exe, src])
    run([exe])
    assert flag.exists()


def test_canary_never_runs_model_and_kit(built, tmp_path: Path) -> None:
    """A canary robot name, bypassing the reader, in a model (Model loads it) and in a
    program built from its export kit (prefix w_); the other names hostile but valid."""
    cc = need_cc()
    from prm_sync import Model
    from prm_sync.codegen.description import DescriptionError, from_dict
    from prm_sync.codegen.generate import build, render
    from prm_sync.library import compile_model

    flag = tmp_path / "canary"
    name = canary_name(flag)
    data = _3rps()
    _set(data, "name", name)
    with pytest.raises(DescriptionError, match="field 'name'"):
        from_dict(data, "canary.toml")  # the reader refuses it; the emitters must hold too
    text = (ROBOTS / "3rps.toml").read_text()
    for old, new in (('unit = "m"', 'unit = "m/s^2 * kg"'), ('name = "2"', 'name = "_"'),
                     ('name = "3"', 'name = "B2_x"')):
        assert old in text
        text = text.replace(old, new, 1)
    (tmp_path / "3rps.toml").write_text(text)
    (tmp_path / "cfg.toml").write_text((ROBOTS / "3rps_config.toml").read_text())
    cfg = config.load(tmp_path / "cfg.toml")
    desc, model, base = build(cfg)
    files, _ = render(cfg, (dataclasses.replace(desc, name=name), model, base))
    out = tmp_path / "model"
    out.mkdir()
    for fname, body in files.items():
        (out / fname).write_text(body)
    compile_model(out, dispatch=False)
    m = Model(cfg, library=out)
    assert not flag.exists(), "the canary ran when the model was loaded"
    meta = m.library.meta
    assert meta.ROBOT == name and meta.COORDINATE_UNITS == ("m/s^2 * kg", "rad", "rad")
    assert meta.LIMB_NAMES == ("1", "_", "B2_x") and "Ixx_upper__" in meta.THETA_NAMES
    q, _ = m.inverse_kinematics(list(meta.HOME))
    assert q.shape == (3,) and all(0.4 < v < 1.0 for v in q)

    kit = tmp_path / "kit"
    kit_export.export(kit, out, prefix="w", cfg=cfg)
    (kit / "name.c").write_text(
        '#include <stdio.h>\n#include "prm.h"\nint main(void)\n{\n'
        "    static const char n[] = PRM_ROBOT_NAME;\n    prm_model model = prm_model_default();\n"
        "    fwrite(n, 1, sizeof n - 1, stdout);\n    return model.theta[0] > 0.0 ? 0 : 1;\n}\n")
    exe = tmp_path / "kit_program"
    run([cc, *STRICT, "-O0", f"-I{kit}", "-o", exe, kit / "name.c",
         *(kit / s for s in kit_export.LIBRARY_SOURCES), "-lm"])
    symbols = run(["nm", exe], text=True).stdout if shutil.which("nm") else ""
    assert "canary" not in symbols
    res = run([exe])
    assert res.stdout == name.encode()
    assert not flag.exists(), "the canary ran in the program built from the export kit"
