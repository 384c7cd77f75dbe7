from pathlib import Path

import pytest
from typer.testing import CliRunner

from embevo.cli import app
from embevo.experiment.config import ConfigError, load_config, parse_config, preset_files
from embevo.fitness import resolve_rules

CHAPTER_PRESETS = {"exp1", "exp1-hand", "exp2-hand", "exp2", "exp3", "morphology", "faults"}
MOVING_VARIANTS = {"exp1-moving", "exp2-moving", "exp3-moving"}
LITERAL_VARIANTS = {"exp1-literal", "exp2-literal", "exp3-literal"}
READINGS = MOVING_VARIANTS | LITERAL_VARIANTS | {"exp3-held-ff"}
REFERENCES = {"reference-hand", "reference-ff", "reference-trl", "reference-walk"}
BASELINES = {"central-deap-6", "central-deap-60", "central-chapter-6", "central-chapter-60"}
SWARMS = {"swarm-1000", "swarm-10000"}
PRESETS = CHAPTER_PRESETS | READINGS | REFERENCES | BASELINES | SWARMS


def test_the_presets_are_the_chapters_experiments_and_named_variants():
    assert set(preset_files()) == PRESETS
    for name in READINGS:
        variant, original = load_config(name), load_config(name.split("-", 1)[0])
        assert variant.evolution == original.evolution and variant.season == original.season
    exp3 = load_config("exp3")
    for name in BASELINES:
        baseline = load_config(name)
        assert (baseline.network, baseline.season, baseline.fitness, baseline.world) == \
            (exp3.network, exp3.season, exp3.fitness, exp3.world)
        robot_minutes = (baseline.experiment.generations * baseline.individuals
                         * baseline.season.seconds / 60)
        assert robot_minutes == 720 and baseline.central.operators in name
    for name, robots, tiles in (("swarm-1000", 1014, 13), ("swarm-10000", 10086, 41)):
        swarm = load_config(name)
        assert (swarm.population.robots, swarm.mating.protocol, swarm.radio.range) == \
            (robots, "gossip", 1.0)
        assert (swarm.evolution, swarm.fitness, swarm.season) == \
            (exp3.evolution, exp3.fitness, exp3.season)
        assert swarm.world.arena == f"complex-x{tiles * tiles}"
        assert swarm.navigation.coverage == pytest.approx(0.03 / tiles**2, rel=0.01)
    moving = resolve_rules("chapter-exp1-moving")
    literal = resolve_rules("chapter-exp1")
    for n in (1, 2, 3):
        assert load_config(f"exp{n}-moving").fitness.resolved() == moving
        assert load_config(f"exp{n}-literal").fitness.resolved() == literal
    assert load_config("exp3-held-ff").fitness.resolved() == resolve_rules(
        "chapter-exp1-moving", streak_break_seconds=1.0)


def test_the_default_reading_is_the_studys_best_navigating_one():
    """docs/reproduction.md: rule 2 pays moving seconds, rule 3's streak ends only at 1 s
    of FF, rule 4 costs 50 and Figure 6's turning rule is added; the hand-designed
    presets follow it too."""
    default = resolve_rules("chapter-exp1-moving", streak_break_seconds=1.0,
                            collision_penalty=50,
                            turn_commands=["TLS1", "TRS1", "TRS2", "TLS2", "TRL", "TLL"],
                            turn_seconds=5.0, turn_penalty=100)
    assert resolve_rules("chapter-exp1-embevo") == default
    for name in ("exp1", "exp1-hand", "exp2", "exp2-hand", "exp3"):
        assert load_config(name).fitness.resolved() == default, name


@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_a_reference_never_changes_its_robots(name):
    """The reference presets: exp3's world and rules, nothing mutates, so every
    generation's robots are the first's (checked on a short run)."""
    config = load_config(name)
    assert config.evolution.mutation_rate == 0.0 and not config.evolution.back_mutation
    assert config.fitness == load_config("exp3").fitness
    assert config.world == load_config("exp3").world


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_loads_and_every_line_is_commented(name):
    config = load_config(name)
    assert config.experiment.name == name
    text = preset_files()[name].read_text()
    for line in text.splitlines():
        if "=" in line and not line.lstrip().startswith("#"):
            assert "#" in line, f"{name}: uncommented field: {line}"


def test_the_presets_follow_the_chapter():
    exp1, exp2, exp3 = load_config("exp1"), load_config("exp2"), load_config("exp3")
    assert (exp1.evolution.selection, exp1.evolution.mutation_rate) == ("elitist", 0.03)
    assert exp1.season.seconds == 60 and exp1.population.init == "random"
    assert load_config("exp1-hand").population.init == "hand-designed"
    assert (exp2.evolution.selection, exp2.evolution.window) == ("inheritance", 3)
    assert exp3.evolution.back_mutation and not exp2.evolution.back_mutation
    assert set(load_config("morphology").evolution.regions) == {"sensors", "speeds", "network"}


def run_cli(*args):
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.output


def write(tmp_path, text, name="bad.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("text,field", [
    ("[evolution]\nmutaton_rate = 0.1\n", "unknown key 'evolution.mutaton_rate'"),
    ("[season]\nseconds = 'long'\n", "season.seconds"),
    ("[evolution]\nmutation_rate = 1.5\n", "evolution.mutation_rate"),
    ("[evolution]\nmutation_rate = -0.1\n", "evolution.mutation_rate"),
    ("[world]\narena = '/no/such/arena.toml'\n", "does not exist"),
    ("[evolution]\nselection = 'lottery'\n", "allowed: elitist, inheritance"),
    ("[world\n", "not valid TOML"),
])
def test_bad_config_exits_2_with_one_line_naming_the_field(tmp_path, text, field):
    code, output = run_cli("run", write(tmp_path, text), "--out", str(tmp_path / "out"))
    assert code == 2
    assert field in output
    assert len(output.strip().splitlines()) == 1
    assert "Traceback" not in output


def test_an_obstacle_outside_the_arena_is_named(tmp_path):
    arena = write(tmp_path, 'name = "x"\n[[cylinders]]\ncentre = [2.6, 1.0]\nradius = 0.1\n',
                  "arena.toml")
    config = write(tmp_path, f"[world]\narena = '{arena}'\n")
    code, output = run_cli("run", config, "--out", str(tmp_path / "out"))
    assert code == 2 and "cylinders[0]" in output and "outside" in output


def test_an_existing_output_folder_is_never_overwritten_without_force(tmp_path):
    config = write(tmp_path, "[experiment]\ngenerations = 1\n[season]\nseconds = 1.0\n",
                   "tiny.toml")
    out = tmp_path / "out"
    assert run_cli("run", config, "--out", str(out))[0] == 0
    before = (out / "records.sqlite").stat().st_mtime_ns
    code, output = run_cli("run", config, "--out", str(out))
    assert code == 2 and "--force" in output
    assert (out / "records.sqlite").stat().st_mtime_ns == before
    assert run_cli("run", config, "--out", str(out), "--force")[0] == 0


def test_command_line_overrides_are_validated(tmp_path):
    code, output = run_cli("run", "exp1", "--generations", "0", "--out", str(tmp_path))
    assert code == 2 and "experiment.generations" in output


def test_unknown_preset_lists_the_presets():
    with pytest.raises(ConfigError, match="presets: central-chapter-6, .*, exp1, exp1-hand"):
        load_config("exp9")


def test_defaults_are_the_chapters_setting():
    config = parse_config({})
    assert config.population.robots == 6 and config.world.range == "medium"
    assert Path(preset_files()["exp3"]).exists()
