import pytest
import typer
from typer.testing import CliRunner

from embevo.cli import app
from embevo.experiment.config import preset_files
from tests.kits.commands import embevo, markdown_tables

COMMANDS = ["run", "resume", "sweep", "plot", "animate", "report", "export", "experiments",
            "arenas", "dashboard", "robot", "world", "monitor", "firmware"]


def test_the_list_of_commands_is_complete():
    assert sorted(c.name for c in typer.main.get_command(app).commands.values()) == sorted(
        COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help(command):
    result = CliRunner().invoke(app, [command, "--help"])
    assert result.exit_code == 0 and "Usage" in result.output


@pytest.mark.parametrize("command", COMMANDS)
def test_help_keeps_every_default_and_bracket_the_source_wrote(command):
    """Help text is printed as written: no bracketed text eaten as markup (which left
    "Output folder ." and "( and )"), no "<bool>" metavar on a flag."""
    text = " ".join(CliRunner().invoke(app, [command, "--help"], terminal_width=100)
                    .output.split())
    assert " . " not in text and not text.endswith(" .") and "( " not in text
    assert " )" not in text
    assert "<bool>" not in text


def test_run_and_sweep_help_name_their_defaults():
    run = " ".join(CliRunner().invoke(app, ["run", "--help"], terminal_width=100)
                   .output.split())
    assert "Output folder [default: results/NAME]" in run
    assert run.count("[default: the experiment's]") == 3
    sweep = " ".join(CliRunner().invoke(app, ["sweep", "--help"], terminal_width=100)
                     .output.split())
    assert "[default: one per core]" in sweep and "[default: results/NAME]" in sweep


def test_arenas_counts_in_words():
    lines = dict(line.split(None, 1) for line in
                 CliRunner().invoke(app, ["arenas"]).output.strip().splitlines())
    assert lines["simple"].endswith("1 wall, 1 box, 1 cylinder")
    assert lines["complex"].endswith("5 walls, 3 boxes, 4 cylinders")


def test_experiments_lists_every_preset_one_line_each():
    result = CliRunner().invoke(app, ["experiments"])
    lines = result.output.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(preset_files())


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "exp1"
    result = CliRunner().invoke(app, ["run", "exp1", "--generations", "4", "--replicates", "2",
                                      "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out


def test_run_writes_records_and_figures(finished_run):
    for name in ("records.sqlite", "figures/fitness-robots.png", "figures/fitness-robots.svg",
                 "figures/fitness-average-best.png", "figures/fitness-average-best.svg"):
        assert (finished_run / name).stat().st_size > 0


def test_plot_and_animate(finished_run):
    assert CliRunner().invoke(app, ["plot", str(finished_run)]).exit_code == 0
    result = CliRunner().invoke(app, ["animate", str(finished_run), "--generation", "2",
                                      "--speed", "20"])
    assert result.exit_code == 0
    lines = result.stderr.splitlines()
    assert lines[0].startswith("animate: replicate 0, generation 2 of ")
    frames = [line for line in lines if line.startswith("drawing frame ")]
    assert frames[0] == f"drawing frame 1 of {frames[-1].split()[-1]}"
    assert frames[-1].split()[2] == frames[-1].split()[-1]  # the last frame is said
    gif = finished_run / "figures" / "season-r0-g2.gif"
    assert gif.read_bytes()[:6] == b"GIF89a"
    bad = CliRunner().invoke(app, ["animate", str(finished_run), "--generation", "9"])
    assert bad.exit_code == 2 and "1..4" in bad.output
    unrecorded = CliRunner().invoke(app, ["animate", str(finished_run), "--generation", "2",
                                          "--replicate", "1"])
    assert unrecorded.exit_code == 2 and "no trajectory" in unrecorded.output


def test_report_gives_the_statistics(finished_run):
    result = CliRunner().invoke(app, ["report", str(finished_run), "--markdown"])
    assert result.exit_code == 0
    checkpoints, totals = markdown_tables(result.output)
    # fewer than 30 generations: the first and the last only
    assert [(r["experiment"], r["reps"], r["gen"]) for r in checkpoints] == [
        ("exp1", "2", "1"), ("exp1", "2", "4")]
    assert {"average", "best", "navigating", "coverage %", "loops %"} <= set(checkpoints[0])
    assert checkpoints[0]["navigating"].endswith("/2")
    (total,) = totals
    assert total["gens"] == "4" and total["goal"] == "4500" and "best drops>100" in total


def test_commands_on_a_folder_without_a_run_exit_2(tmp_path):
    for args in (["plot", str(tmp_path)], ["report", str(tmp_path)],
                 ["resume", str(tmp_path)], ["animate", str(tmp_path), "--generation", "1"]):
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 2 and "holds no run" in result.output


def test_a_run_says_what_its_robots_did_and_warns_of_circling(tmp_path):
    """The chapter's rules as the previous default read them pay a robot circling on TRL
    4576: the run ends with the warning, and its behaviour line says it does not navigate."""
    config = tmp_path / "circling.toml"
    config.write_text('extends = "reference-trl"\n[experiment]\nname = "circling"\n'
                      'replicates = 2\ngenerations = 2\n[fitness]\n'
                      'rules = "chapter-exp1-moving"\nstreak_break_seconds = 1.0\n')
    outcome = embevo("run", config, "--out", tmp_path / "out")
    assert outcome.code == 0, outcome.err
    assert "warning: high fitness while circling (loop share 100 %)" in outcome.err
    (line,) = [line for line in outcome.out.splitlines() if line.startswith("behaviour:")]
    assert line.startswith("behaviour: generation 2: the population navigates in 0 of 2 "
                           "replicate(s)") and "loops 100 % of the time" in line


def test_the_progress_bar_shows_no_fitness_before_the_first_generation(monkeypatch):
    """On a terminal the bar once started at "avg 0.0 best 0.0", a fitness no generation
    had; it shows "-" until the first generation ends, then that generation's."""
    import io

    from rich.console import Console

    from embevo.cli import common
    from embevo.cli.progress import generation_progress

    screen = io.StringIO()
    monkeypatch.setattr(common, "console", Console(file=screen, force_terminal=True, width=100))
    with generation_progress("exp3", 120, 0) as show:
        common.console.file.flush()
        before = screen.getvalue()
        show(1, 3002.7, 3316.0, 1.5)
    after = screen.getvalue()
    assert "0.0" not in before.replace("0:00:00", "")
    assert "avg       -  best       -" in before
    assert "avg  3002.7  best  3316.0" in after
