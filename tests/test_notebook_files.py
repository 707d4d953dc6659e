"""The stored notebooks open clean: the kernelspec that the pinned ipykernel installs, the byte
layout that nbformat (and so JupyterLab) writes, and no self-check feedback shown twice."""

import copy
import json
from pathlib import Path

import nbformat
import pytest
from ipykernel.kernelspec import KERNEL_NAME, get_kernel_dict

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((REPO / "notebooks").rglob("*.ipynb"))
NOTEBOOKS = [p for p in NOTEBOOKS if ".ipynb_checkpoints" not in p.parts]


def installed_kernelspec() -> dict:
    """The kernelspec metadata JupyterLab writes for the kernel the pinned ipykernel installs."""
    spec = get_kernel_dict()
    return {"display_name": spec["display_name"], "language": spec["language"], "name": KERNEL_NAME}


def kernelspec_problems(nb) -> list[str]:
    want = installed_kernelspec()
    have = nb.get("metadata", {}).get("kernelspec", {})
    return [f"kernelspec {key} is {have.get(key)!r}, the installed kernel's is {value!r}"
            for key, value in want.items() if have.get(key) != value]


def doubled_feedback(nb) -> list[int]:
    """Indices of code cells whose printed text also shows as a quoted return value."""
    out = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        printed = "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream")
        for o in cell.outputs:
            value = o.get("data", {}).get("text/plain", "") if o.output_type == "execute_result" else ""
            if value[:1] in "'\"" and value.strip("'\"").strip() and value.strip("'\"") in printed:
                out.append(i)
    return out


def test_the_pinned_kernel_is_python3_ipykernel():
    assert installed_kernelspec() == {"display_name": "Python 3 (ipykernel)", "language": "python",
                                      "name": "python3"}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.relative_to(REPO / "notebooks").as_posix())
def test_notebook_opens_and_saves_clean(path):
    raw = path.read_text(encoding="utf-8")
    nb = nbformat.reads(raw, as_version=4)
    assert kernelspec_problems(nb) == []
    assert nbformat.writes(nb) + "\n" == raw, "saving without an edit changes the file: re-save it with nbformat"
    assert doubled_feedback(nb) == [], "a cell shows its self-check feedback twice: assign the result (_ = check_...)"


def test_the_checks_see_a_stale_kernelspec_and_doubled_feedback():
    nb = nbformat.read(REPO / "notebooks" / "03_state_equations.ipynb", as_version=4)
    stale = copy.deepcopy(nb)
    stale.metadata.kernelspec.display_name = "Python 3"
    assert kernelspec_problems(stale) == ["kernelspec display_name is 'Python 3', the installed kernel's is "
                                          "'Python 3 (ipykernel)'"]
    cell = nbformat.v4.new_code_cell("check_close('E', 1, expected=1)", outputs=[
        nbformat.v4.new_output("stream", name="stdout", text="E: correct.\n"),
        nbformat.v4.new_output("execute_result", data={"text/plain": "'E: correct.'"}, execution_count=1)])
    stale.cells.append(cell)
    assert doubled_feedback(stale) == [len(stale.cells) - 1]
    assert json.loads(nbformat.writes(stale))["metadata"]["kernelspec"]["display_name"] == "Python 3"


def test_chunks_cut_inside_a_line_read_as_the_line():
    from printed import printed

    cell = nbformat.v4.new_code_cell("print(...)", outputs=[
        nbformat.v4.new_output("stream", text="a.csv: recording a.csv"), nbformat.v4.new_output("stream", text="\n   ended by"),
        nbformat.v4.new_output("execute_result", data={"text/plain": "42"}, execution_count=1)])
    nb = nbformat.v4.new_notebook(cells=[cell])
    assert printed(nb) == "a.csv: recording a.csv\n   ended by"
    assert "42" in printed(nb, plain=True) and "42" not in printed(nb)
    # joined with a newline per chunk (as before) the line is broken in two
    assert "\n".join(o.get("text", "") for o in cell.outputs) != printed(nb)
