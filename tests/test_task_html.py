"""The task's HTML report: step buttons that move the part, the gripper and the vise."""

from __future__ import annotations

import json
import re
from importlib import resources

import numpy as np
import pytest

from gripselect.report.taskhtml import task_html, task_view, write_task_html
from gripselect.taskplan import task

from test_report_html import _load, browser  # noqa: F401  (the headless-Chromium fixture)

CUBE = str(resources.files("gripselect") / "examples" / "cube.flat")


@pytest.fixture(scope="module")
def cube_task():
    return task(CUBE, "TRANSFER cube FROM table TO vise FOR deburring S2", gripper="cdws-gripper", vise="cdws-vise",
                rest_on="f4")


def test_view_follows_the_steps(cube_task):
    view = task_view(cube_task)
    assert [s["name"] for s in view["steps"]] == [s.name for s in cube_task.steps]
    op = next(s for s in view["steps"] if s["name"] == "operation")
    assert "gripper" not in op and "vise" in op  # the gripper is away during the operation
    grasp = view["steps"][1]
    # the gripper's boxes are drawn where the step puts the gripper
    xyz = np.column_stack([grasp["gripper"]["x"], grasp["gripper"]["y"], grasp["gripper"]["z"]])
    g2w = cube_task.steps[1].gripper2world
    centre = xyz.mean(axis=0)
    assert np.linalg.norm(centre[:2] - g2w[:2, 3]) < 1.0


def test_page_has_a_button_per_step(cube_task):
    page = task_html(cube_task)
    buttons = re.findall(r'<button type="button" class="gs-step[^"]*" data-step="(\d+)"', page)
    assert [int(b) for b in buttons] == list(range(len(cube_task.steps)))
    assert 'id="gs-step-slider"' in page and f'max="{len(cube_task.steps) - 1}"' in page
    data = json.loads(re.search(r'<script type="application/json" id="gs-task-data">(.*?)</script>', page, re.S).group(1))
    assert data["schema"] == "gripselect.task/1" and len(data["steps"]) == len(cube_task.steps)
    assert "https://" not in page.split("<script>")[0]


def test_step_buttons_move_the_scene(cube_task, tmp_path, browser):  # noqa: F811
    path = write_task_html(cube_task, tmp_path / "task.html")
    page, url = _load(browser, path)
    assert page.errors() == []
    assert page.requests(url) == []

    def part_z():
        return page.eval("Math.min.apply(null, document.getElementById('gs-task-plot').data[0].z)")

    assert part_z() == pytest.approx(0.0, abs=1e-3)  # step 1: on the table
    page.eval("document.querySelectorAll('button.gs-step')[2].click(); true")  # lift
    page.wait_for("window.gripselectStep === 2")
    assert part_z() == pytest.approx(cube_task.steps[2].part2world[2, 3] - cube_task.steps[0].part2world[2, 3] + 0.0, abs=1e-3)
    traces = page.eval("document.getElementById('gs-task-plot').data.map(t => t.name)")
    assert "gripper" in traces and "vise" in traces
    page.eval("document.querySelectorAll('button.gs-step')[8].click(); true")  # the operation: gripper away
    page.wait_for("window.gripselectStep === 8")
    assert "gripper" not in page.eval("document.getElementById('gs-task-plot').data.map(t => t.name)")
    assert page.errors() == []
