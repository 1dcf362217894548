"""`sbc report`: the HTML report, its figures, escaping, partial data, browser and wheel.

Every input is built here by code: a small sweep folder of sbc logs written
with `SessionLogWriter` (docs/log-format.md) on a 2 x 2 condition grid, or a
per-approach table. The browser test opens the report in headless Chromium;
it skips only outside CI when Chromium is missing. The wheel test builds and
installs the wheel in a fresh virtual environment outside the repository
and renders a report from there.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import math
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import venv
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from sbc_cli.cli import main
from sbc_cli.config import Config, config_from_dict, tomllib
from sbc_cli.errors import OutputExistsError
from sbc_cli.files.manifest import log_entry
from sbc_cli.logs.writer import SessionLogWriter
from sbc_cli.metrics.gather import gather
from sbc_cli.model.policies import POLICY_COLORS
from sbc_cli.report import figures as figs
from sbc_cli.report.render import (
    ReportError,
    ReportSection,
    ReportTable,
    config_toml,
    render_report,
)

ROOT = Path(__file__).resolve().parents[1]
POLICIES = ("positive", "negative", "bell")
MALICIOUS = "<img src=x onerror=alert(1)>&\"'"
FIGURE_IDS = ["fig1", "fig2", "fig3", "fig4", "fig6", "fig7a", "fig8", "fig9", "fig10", "fig15"]


def small_config() -> Config:
    """Two intent and two autonomy levels: a 2 x 2 grid keeps the figures quick."""
    cfg = Config()
    trial = dataclasses.replace(cfg.trial, intent_levels_s=(0.0, 10.0),
                                autonomy_levels_m=(0.0, 0.04))
    return dataclasses.replace(cfg, trial=trial)


# --------------------------------------------------------------------------- fixtures by code


def _vec(v: np.ndarray) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def write_trial(path: Path, cfg: Config, policy: str, il: int, al: int, set_index: int,
                seed: int, n_approaches: int = 2) -> None:
    """One synthetic trial: straight-line approaches blended with a constant alpha."""
    rng = np.random.default_rng([seed, il, al, set_index, POLICIES.index(policy)])
    dt = cfg.dt
    offset = cfg.trial.autonomy_levels_m[al]
    alpha = {"positive": 0.3, "negative": 0.6, "bell": 0.45}[policy]
    if policy == "positive" and offset > 0:
        alpha = 0.97  # follows the robot to the offset target: gets stuck, never succeeds
    meta = {"source": "test_report", "policy": policy, "intent_level": il, "autonomy_level": al,
            "intent_tau_s": cfg.trial.intent_levels_s[il], "autonomy_offset_m": offset,
            "set": set_index, "seed": seed, "success_radius": cfg.trial.success_radius,
            "rate_hz": cfg.trial.rate_hz, "config": cfg.to_json(),
            "config_digest": cfg.digest()}
    dt_ns = round(1e9 * dt)
    clock = 0
    with SessionLogWriter(path, meta) as log:
        for k in range(n_approaches):
            true = np.array([0.05 * k, 0.15, 0.0])
            nominal = true + np.array([offset, 0.0, 0.0])
            speed = cfg.human.speed * rng.uniform(0.8, 1.2)
            tip = np.zeros(3)
            log.approach_event(clock, {"approach": k, "event": "start", "bolt": k,
                                       "t": 0.0, "true": _vec(true), "outcome": None,
                                       "duration": None})
            outcome, i = "timeout", 0
            for i in range(400):
                to_true, to_nom = true - tip, nominal - tip
                x = to_true / max(np.linalg.norm(to_true), 1e-12) * speed
                dn = float(np.linalg.norm(to_nom))
                y = to_nom / max(dn, 1e-12) * min(speed, dn / dt)
                m = (1 - alpha) * x + alpha * y
                log.step(clock + i * dt_ns, {
                    "approach": k, "t": i * dt, "tip": _vec(tip), "x": _vec(x), "y": _vec(y),
                    "m": _vec(m), "alpha": alpha, "conf_in": alpha, "conf_au": 1.0,
                    "nominal_id": k, "nominal": _vec(nominal), "true_id": k,
                    "true": _vec(true)})
                if np.linalg.norm(true - tip) <= cfg.trial.success_radius:
                    outcome = "success"
                    break
                tip = tip + m * dt
            end = clock + i * dt_ns
            log.approach_event(end, {"approach": k, "event": "end", "bolt": k, "t": i * dt,
                                     "true": _vec(true), "outcome": outcome,
                                     "duration": i * dt})
            clock = end + dt_ns


def make_run(folder: Path, cfg: Config, seed: int = 7, sets: int = 3,
             conditions: tuple[tuple[int, int], ...] = ((0, 0), (0, 1), (1, 0), (1, 1))
             ) -> Path:
    """A sweep folder as `sbc simulate` writes it: logs/ and manifest.json."""
    planned, written = [], []
    for il, al in conditions:
        for s in range(sets):
            for p in POLICIES:
                rel = f"logs/i{il}_a{al}/set{s:04d}_{p}.mcap"
                write_trial(folder / rel, cfg, p, il, al, s, seed)
                item = {"path": rel, "policy": p, "intent_level": il, "autonomy_level": al,
                        "set": s}
                planned.append(item)
                written.append(log_entry(folder, rel, **{k: v for k, v in item.items()
                                                         if k != "path"}))
    manifest = {"format": "sbc-sweep", "format_version": "1", "complete": True, "seed": seed,
                "sets": sets, "policies": list(POLICIES), "config": cfg.to_dict(),
                "config_digest": cfg.digest(), "planned": planned, "written": written,
                "calibration": {"reading": "distance", "sigma_n": [0.0, 0.1],
                                "sigma_a": [0.0, 0.04], "sets": 2}}
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return folder


def make_table(rows: list[tuple[int, int, str, bool, float, float, float]],
               source: str = "synthetic") -> pd.DataFrame:
    """A per-approach table (docs/metrics.md columns used by the report)."""
    out = []
    for k, (il, al, p, ok, t, h, f) in enumerate(rows):
        out.append({"source": f"{source}/{p}", "policy": p, "intent_level": il,
                    "autonomy_level": al, "set": k % 4, "approach": k, "success": ok,
                    "completion_time": t if ok else math.nan, "helpfulness": h,
                    "friendliness": f, "seed": 3, "config_digest": "abc123",
                    "participant": ""})
    return pd.DataFrame(out)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_run(tmp_path_factory.mktemp("run"), small_config())


@pytest.fixture(scope="module")
def report(run_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    """The report of the run folder, through the CLI (exit 0 expected)."""
    out = tmp_path_factory.mktemp("out") / "report.html"
    result = CliRunner().invoke(main, ["report", str(run_dir), "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out, out.read_text(encoding="utf-8"), result.output


# --------------------------------------------------------------------------- checks


class _Refs(HTMLParser):
    """Collects the URL-bearing attributes of the real elements of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[str] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        for name, value in attrs:
            if name in ("src", "href", "srcset", "poster", "data", "action", "formaction"):
                self.urls.append(value or "")


def network_refs(text: str) -> list[str]:
    """Every src/href/url() that is not an inline data: URI or an in-page anchor."""
    parser = _Refs()
    parser.feed(text)
    bad = [u for u in parser.urls if not (u.startswith("data:") or u.startswith("#"))]
    bad += [t for t in parser.tags if t in ("link", "iframe", "object", "embed", "base")]
    for style in re.findall(r"<style>(.*?)</style>", text, flags=re.S):
        bad += [u for u in re.findall(r"url\(\s*['\"]?([^)'\"]+)", style)
                if not u.startswith("data:")]
        bad += re.findall(r"@import\b", style)
    return bad


def test_report_of_run_folder_has_every_figure_and_section(report, run_dir: Path):
    out, text, output = report
    assert "wrote" in output
    for fid in FIGURE_IDS:
        assert f'<figure id="{fid}"' in text, fid
    for sid in ("data", "missing", "model", "scene", "results", "illustration", "config"):
        assert f'<section id="{sid}"' in text, sid
    # Table of contents: every anchor resolves to an id in the page.
    ids = set(re.findall(r'\bid="([^"]+)"', text))
    anchors = re.findall(r'href="#([^"]+)"', text)
    assert anchors and set(anchors) <= ids
    # Provenance in the captions: sets, seed and config digest of the run.
    cfg = small_config()
    assert "3 set(s) per condition" in text
    assert "seed 7" in text
    assert cfg.digest() in text
    assert "72 approaches" in text  # 4 conditions x 3 sets x 3 policies x 2 approaches
    # Success and comparison tables, with every condition and policy.
    assert 'id="table-success"' in text and 'id="table-tests"' in text
    assert text.count("<figcaption>") == len(FIGURE_IDS)


def test_report_images_are_inline_pngs_with_alt_text(report):
    _, text, _ = report
    imgs = re.findall(r"<img\b[^>]*>", text)
    assert len(imgs) == len(FIGURE_IDS)
    for tag in imgs:
        src = re.search(r'src="data:image/png;base64,([^"]+)"', tag)
        assert src is not None, tag[:80]
        assert base64.b64decode(src.group(1))[:8] == b"\x89PNG\r\n\x1a\n"
        alt = re.search(r'alt="([^"]*)"', tag)
        assert alt is not None and len(alt.group(1)) > 10


def test_report_is_self_contained_without_network_urls(report):
    _, text, _ = report
    assert network_refs(text) == []
    assert "http://" not in text and "https://" not in text
    assert "Content-Security-Policy" in text and "default-src 'none'" in text
    assert "<style>" in text and ".figure" in text  # the CSS is inline


def test_report_config_section_reads_back_as_the_config(report):
    _, text, _ = report
    pre = re.search(r"<pre>(.*?)</pre>", text, flags=re.S)
    assert pre is not None
    data = tomllib.loads(html.unescape(pre.group(1)))
    assert config_from_dict(data) == small_config()
    assert config_toml(small_config()) == html.unescape(pre.group(1))


def test_report_refuses_to_overwrite(report, run_dir: Path, tmp_path: Path):
    out, _, _ = report
    with pytest.raises(OutputExistsError):
        render_report([run_dir], out)
    result = CliRunner().invoke(main, ["report", str(run_dir), "--out", str(out)])
    assert result.exit_code == 2
    assert "--force" in result.output


def test_report_cli_help_has_example():
    result = CliRunner().invoke(main, ["report", "--help"])
    assert result.exit_code == 0, result.output
    assert "sbc report runs/smoke --out runs/smoke/report.html" in result.output


def test_report_cli_nothing_usable_exits_1(tmp_path: Path):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "r.html"
    result = CliRunner().invoke(main, ["report", str(tmp_path / "empty"), "--out", str(out)])
    assert result.exit_code == 1, result.output
    assert not out.exists()
    with pytest.raises(ReportError):
        render_report([tmp_path / "empty"], out)


def test_escaping_partial_data_and_extra_sections(tmp_path: Path):
    # One policy only, in one condition of four, from a file with a hostile name.
    rows = [(0, 1, "bell", True, 10 + 0.1 * k, 0.3, 0.9) for k in range(8)]
    rows += [(0, 1, "bell", False, 0, 0.1, 0.5)]
    table = make_table(rows, source=MALICIOUS)
    table.loc[0, "participant"] = "<b>p01</b>"
    path = tmp_path / f"{MALICIOUS}.csv"
    table.to_csv(path, index=False)
    extra = ReportSection(id="data", title=f"Findings {MALICIOUS}",
                          paragraphs=[f"finding {MALICIOUS}"], items=["<script>x</script>"],
                          tables=[ReportTable(id="t", title="t", caption=MALICIOUS,
                                              columns=["a"], rows=[[MALICIOUS]])])
    out = tmp_path / "r.html"
    res = render_report([path], out, config=small_config(), title=f"T {MALICIOUS}",
                        sections=[extra])
    text = out.read_text(encoding="utf-8")
    assert MALICIOUS not in text
    assert "<img src=x" not in text and "<script>x" not in text and "<b>p01" not in text
    assert html.escape(MALICIOUS) in text or "&lt;img src=x onerror=alert(1)&gt;" in text
    assert network_refs(text) == []
    # The extra section is listed, with a unique id (it asked for "data", which is taken).
    assert '<section id="data-2" class="section extra">' in text
    assert 'href="#data-2"' in text
    # Partial data: what is there is drawn, the rest is named.
    assert res.policies == ["bell"]
    assert res.conditions == ["i0_a1"]
    missing = " ".join(res.missing)
    assert "3 of 4 conditions have no data" in missing
    assert "No simulation data of the positive, negative policies" in missing
    assert "nothing to be compared with" in missing
    assert "Partial data" in text
    assert [f.id for f in res.figures if f.id in ("fig8", "fig9", "fig10")] == \
        ["fig8", "fig9", "fig10"]
    assert not res.partial  # every input was used


def test_cli_exit_3_when_inputs_skipped_or_logs_missing(tmp_path: Path):
    cfg = small_config()
    run = make_run(tmp_path / "run", cfg, sets=1, conditions=((0, 0),))
    lost = run / "logs/i0_a0/set0000_negative.mcap"
    lost.unlink()
    out = tmp_path / "r.html"
    result = CliRunner().invoke(main, ["report", str(run), str(tmp_path / "nope.csv"),
                                       "--out", str(out)])
    assert result.exit_code == 3, result.output
    assert "skipped" in result.output and "nope.csv" in result.output
    text = out.read_text(encoding="utf-8")
    assert "recorded in manifest.json but not on disk" in text
    assert "set0000_negative.mcap" in text
    assert "No simulation data of the negative policy" in text


def test_folder_table_is_used_only_when_it_covers_the_logs(run_dir: Path, tmp_path: Path):
    from sbc_cli.metrics.compute import compute_metrics

    folder = tmp_path / "copy"
    shutil.copytree(run_dir, folder)
    table = compute_metrics([folder], small_config()).approaches
    table.to_csv(folder / "metrics.csv", index=False)
    run = gather([folder])
    assert run.config == small_config() and "manifest" in run.config_source
    assert run.used[0][1] == "metrics table in the run folder"
    assert len(run.table) == 72
    # A log newer than the table: the table may be stale, so the logs are read.
    log = next(folder.rglob("*.mcap"))
    t = (folder / "metrics.csv").stat().st_mtime + 10
    os.utime(log, (t, t))
    run = gather([folder])
    assert "log(s), metrics computed" in run.used[0][1]
    assert len(run.table) == 72
    assert any("newer" in w for w in run.warnings)


def test_condition_grid_hides_low_success_boxes_and_draws_markers():
    cfg = small_config()
    rows = []
    for k in range(10):
        rows.append((0, 0, "positive", k == 0, 12.0 + k, 0.5, 0.8))  # 10 % success
        rows.append((0, 0, "negative", True, 9.0 + 0.1 * k, 0.6, 0.7))
        rows.append((0, 0, "bell", k < 9, 10.0 + 0.1 * k, 0.4, 0.9))  # 90 %
    table = make_table(rows)
    tests = pd.DataFrame([
        {"intent_level": 0, "autonomy_level": 0, "measure": "completion_time",
         "policy": "negative", "marker": "dot"},
        {"intent_level": 0, "autonomy_level": 0, "measure": "completion_time",
         "policy": "positive", "marker": "circle"},
    ])
    fig = figs.fig8_completion(table, cfg, tests)
    ax = fig.axes[0]  # intent L0, autonomy L0
    boxes = [p for p in ax.patches if type(p).__name__ == "PathPatch"]
    assert len(boxes) == 2  # positive hidden (10 % < 20 %)
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels == ["10%", "", "90%"]
    filled = [ln for ln in ax.lines if ln.get_marker() == "o"
              and ln.get_markerfacecolor() != "none"]
    assert len(filled) == 1  # the negative's dot; the hidden positive box gets no marker
    assert filled[0].get_markerfacecolor() == POLICY_COLORS["negative"] or \
        tuple(filled[0].get_markerfacecolor()[:3]) == \
        tuple(int(POLICY_COLORS["negative"][i:i + 2], 16) / 255 for i in (1, 3, 5))
    # Cells without data say so.
    texts = [t.get_text() for a in fig.axes for t in a.texts]
    assert texts.count("no data") == 3


# --------------------------------------------------------------------------- browser


def _chromium() -> str | None:
    found = shutil.which("chromium")
    if found:
        return found
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


@pytest.mark.browser
def test_report_opens_in_headless_chromium(report, tmp_path: Path):
    browser = _chromium()
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is missing in CI (.ci/install installs it)")
        pytest.skip("chromium is not installed (outside CI)")
    out, text, _ = report
    flags = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}", "--hide-scrollbars"]
    url = out.resolve().as_uri()
    dom = subprocess.run([*flags, "--virtual-time-budget=10000", "--dump-dom", url],
                         capture_output=True, text=True, timeout=90)
    assert dom.returncode == 0, dom.stderr[-2000:]
    body = re.search(r"<body[^>]*>", dom.stdout)
    assert body is not None, dom.stdout[:500]
    assert 'data-images-ok="true"' in body.group(0), body.group(0)
    n_img = len(re.findall(r"<img\b", text))
    assert f'data-images="{n_img}"' in body.group(0)
    shot = tmp_path / "screenshot.png"
    res = subprocess.run([*flags, f"--screenshot={shot}", "--window-size=1280,4000", url],
                         capture_output=True, text=True, timeout=90)
    assert res.returncode == 0, res.stderr[-2000:]
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(data[16:20], "big") == 1280
    assert len(data) > 50_000  # a rendered page, not a blank one


# --------------------------------------------------------------------------- wheel


def _build_wheel(src: Path, dist: Path) -> Path:
    py = sys.executable
    probe = subprocess.run([py, "-m", "build", "--version"], capture_output=True)
    has_build = probe.returncode == 0
    cmd = ([py, "-m", "build", "--wheel", "--outdir", str(dist), str(src)] if has_build
           else [py, "-m", "pip", "wheel", str(src), "--no-deps", "-w", str(dist)])
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=src)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    wheels = sorted(dist.glob("sbc-*.whl"))
    assert wheels, list(dist.iterdir())
    return wheels[-1]


@pytest.mark.slow
def test_wheel_ships_the_templates(tmp_path: Path):
    # Build from a copy, so nothing (build/, *.egg-info) is written into the repository.
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("sbc_cli", "templates"):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    wheel = _build_wheel(src, tmp_path / "dist")
    import zipfile

    names = zipfile.ZipFile(wheel).namelist()
    for t in ("base.html", "report.html", "_figure.html", "_table.html", "report.css"):
        assert f"sbc_cli/templates/{t}" in names, t

    # A fresh environment; its dependencies come from this one through a .pth file
    # (a plain path: the editable install's own .pth there is not processed).
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    bin_dir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    vpy = bin_dir / "python"
    purelib = subprocess.run([str(vpy), "-c", "import sysconfig; "
                              "print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    (Path(purelib) / "sbc_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    inst = subprocess.run([str(vpy), "-m", "pip", "install", "--no-deps", "--no-index", "-q",
                           str(wheel)], capture_output=True, text=True, env=env, timeout=300)
    assert inst.returncode == 0, inst.stdout[-2000:] + inst.stderr[-2000:]

    outside = tmp_path / "elsewhere"
    outside.mkdir()
    where = subprocess.run([str(vpy), "-c", "import sbc_cli, importlib.resources as r; "
                            "print(sbc_cli.__file__); print(r.files('sbc_cli.templates'))"],
                           capture_output=True, text=True, env=env, cwd=outside, check=True)
    for line in where.stdout.split():
        assert Path(line).resolve().is_relative_to(env_dir.resolve()), where.stdout
    rows = [(0, a, p, True, 10.0 + 0.1 * k + a, 0.5, 0.9) for a in (0, 1)
            for p in POLICIES for k in range(5)]
    make_table(rows).to_csv(outside / "metrics.csv", index=False)
    cfg = outside / "small.toml"
    cfg.write_text(config_toml(small_config()))
    res = subprocess.run([str(bin_dir / "sbc"), "report", "metrics.csv", "--out", "r.html",
                          "--config", "small.toml", "--title", "from the wheel"],
                         capture_output=True, text=True, env=env, cwd=outside, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    text = (outside / "r.html").read_text(encoding="utf-8")
    assert "<title>from the wheel</title>" in text
    assert text.count("data:image/png;base64,") == len(FIGURE_IDS)
    assert network_refs(text) == []


def test_folder_tables_skip_other_outputs_and_cover_is_by_path_suffix(tmp_path):
    from sbc_cli.files.discover import Source, folder_tables
    from sbc_cli.files.tables import table_is_current

    for name in ("compare.csv", "findings.json", "reproduce.json", "a.csv", "metrics.csv"):
        (tmp_path / name).write_text("x\n")
    assert [p.name for p in folder_tables(tmp_path)] == ["metrics.csv", "a.csv"]
    logs = [tmp_path / "logs" / "i0_a0" / f"set{i:04d}_bell.mcap" for i in range(3)]
    for f in logs:
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(b"")
    table_path = tmp_path / "metrics.csv"
    table_path.touch()
    source = Source(tmp_path, "folder", logs=logs)
    rows = pd.DataFrame({"source": [f"/elsewhere/run/logs/i0_a0/set{i:04d}_bell.mcap"
                                    for i in range(3)]})
    assert table_is_current(rows, table_path, source) is None
    partial = pd.DataFrame({"source": ["/x/logs/i0_a0/set0000_bell.mcap",
                                       "/x/logs/i0_a0/xset0001_bell.mcap"]})
    assert "2 log(s)" in table_is_current(partial, table_path, source)
    extra = pd.DataFrame({"source": [*rows["source"], "/x/logs/i0_a0/set0009_bell.mcap"]})
    assert "not in the run" in table_is_current(extra, table_path, source)
