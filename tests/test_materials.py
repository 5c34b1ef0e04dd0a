"""One population type, converted once: `materials.validate` at the entry points, and only its validated,
immutable `Materials` below them; each material's replica noise fixed by the material alone."""

import json

import numpy as np
import pytest

import jaxgran
from jaxgran import __main__ as cli
from jaxgran import evaluation, materials, measurement
from jaxgran.materials import Materials
from jaxgran.scene import sheet

GECCO2023 = jaxgran.gecco2023()


def binary_and_continuous():
    """A binary genome of the gecco2023 scene (stiffness 1 or 10 at its ports) and a continuous material."""
    bits = np.random.default_rng(0).integers(0, 2, 30)
    k = np.where(bits == 1, GECCO2023.k_stiff, GECCO2023.k_soft)
    return bits, k, np.linspace(1.0, 10.0, 30)


@pytest.fixture
def counted(monkeypatch):
    """Counts of the conversions of genomes (`_as_bits`) and validations of stiffness (`_checked`)."""
    counts = {"_as_bits": 0, "_checked": 0}
    for name in counts:
        original = getattr(materials, name)

        def counting(*args, name=name, original=original):
            counts[name] += 1
            return original(*args)
        monkeypatch.setattr(materials, name, counting)
    return counts


def test_one_evaluate_converts_and_validates_once(counted, short, random_genomes):
    """Relax, the replicas' jitter, the drive and the result all use the one conversion."""
    jaxgran.evaluate(random_genomes[:2], short, replicas=2)
    assert counted == {"_as_bits": 1, "_checked": 0}
    counted.update(_as_bits=0)
    k = np.where(random_genomes[:2] == 1, short.k_stiff, short.k_soft)
    jaxgran.evaluate(Materials(k, np.array(short.input_disks)), short, replicas=2)
    assert counted == {"_as_bits": 0, "_checked": 1}


def test_a_material_keeps_its_key_and_noise_in_any_batch():
    """A binary material has the key of its bits alone, beside a continuous one or given as bits, and so
    the same replica noise; a continuous material has its own float key."""
    bits, k_binary, k_continuous = binary_and_continuous()
    alone = materials.validate(bits, GECCO2023)
    mixed = materials.validate(Materials(np.stack([k_binary, k_continuous])), GECCO2023)
    assert mixed.keys[0] == alone.keys[0] == tuple(np.packbits(bits.astype(np.uint8)).tolist())
    assert len(mixed.keys[1]) == 2 * 30 + 2 and mixed.bits is None
    noise = lambda m: measurement.jitter(m, GECCO2023, 3, 1e-10, seed=5)
    np.testing.assert_array_equal(noise(mixed)[0], noise(alone)[0])
    continuous = materials.validate(Materials(k_continuous[None]), GECCO2023)
    np.testing.assert_array_equal(noise(mixed)[1], noise(continuous)[0])


def test_lists_and_integers_are_the_same_material_as_float_arrays():
    """A `Materials` of lists, or of integer stiffness, validates into the float64 arrays and keys of
    the float one (not a TypeError later, nor other noise)."""
    k = np.arange(1, 31) % 10 + 1
    as_float = materials.validate(Materials(k.astype(float), np.array([11, 26])), GECCO2023)
    for given in (Materials(k.tolist(), [11, 26]), Materials(k, np.array([[11, 26]]))):
        m = materials.validate(given, GECCO2023)
        assert m.stiffness.dtype == np.float64 and m.inputs.dtype == np.int64 and m.keys == as_float.keys
        np.testing.assert_array_equal(m.stiffness, as_float.stiffness)


def test_validated_materials_are_immutable_and_required_below_the_entry_points():
    bits, k_binary, _ = binary_and_continuous()
    m = materials.validate(bits, GECCO2023)
    with pytest.raises(ValueError, match="read-only"):
        m.stiffness[0, 0] = 5.0
    assert materials.validate(m, GECCO2023) is m  # validated for these scene facts: as it is
    raw = Materials(k_binary[None])
    with pytest.raises(TypeError, match="materials.validate"):
        measurement.jitter(raw, GECCO2023, 2, 1e-10, seed=0)
    with pytest.raises(TypeError, match="materials.validate"):
        evaluation.drive(raw, np.zeros((1, 30, 2)), measurement.drive_plan(GECCO2023), GECCO2023)
    with pytest.raises(TypeError, match="materials.validate"):  # validated for another sheet
        materials.fractions(materials.validate(bits[:6], sheet(2, 3)), GECCO2023)


def test_the_public_relax_validates_before_any_work():
    with pytest.raises(ValueError, match=r"stiffness must be finite and in \[k_soft, k_stiff\]"):
        evaluation.relax(Materials(np.full((1, 30), 11.0)), GECCO2023)


def test_bits_given_with_materials_must_be_theirs():
    bits, k_binary, k_continuous = binary_and_continuous()
    assert materials.validate(Materials(k_binary, bits=bits), GECCO2023).bits.tolist() == [bits.tolist()]
    with pytest.raises(ValueError, match="Materials.bits must be the genomes of its stiffness"):
        materials.validate(Materials(k_continuous, bits=bits), GECCO2023)


def test_the_command_line_at_one_stiffness_simulates_and_names_the_genome_given(capsys):
    """At `k_soft == k_stiff` soft and stiff stay two materials of the pair table: the command line
    simulates the bits given, as `evaluate(bits)` does, and names that genome (it used to simulate all-soft
    fractions and print 111111)."""
    genome = "101101"
    flags = ["--sheet", "2x3", "--set", "steps=1000", "--set", "record_start=500", "--set", "k_stiff=1",
             "--replicas", "1"]
    assert cli.main(["evaluate", genome, *flags, "--json"]) == 0
    (record,) = json.loads(capsys.readouterr().out)
    scene = sheet(2, 3, steps=1000, record_start=500, k_stiff=1.0)
    direct = jaxgran.evaluate(genome, scene, replicas=1)
    assert record["genome"] == genome
    assert record["gains"]["7"]["11"] == float(direct.gains[0, 0, -1])
    all_soft = jaxgran.evaluate("000000", scene, replicas=1)
    assert float(direct.gains[0, 0, -1]) != float(all_soft.gains[0, 0, -1])
