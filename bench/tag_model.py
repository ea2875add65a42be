"""Tag (Pineau, Gordon & Thrun 2003, "Point-based value iteration") as a Cassandra ``.POMDP``
text, written by this project from the paper's description (no file of anyone else's is read or
copied), for the big-model benchmark (``bench/bench_mcts.py --big``).

    python bench/tag_model.py OUT.POMDP [--opponent-major]    # write the file
    load_tag(folder)        # the model, written there and read by sciltl's own .POMDP reader

The rules implemented here (where the paper leaves a choice, the choice is ours):

* **Map.** 29 cells: a corridor 10 wide and 2 high (rows y = 0 and 1, x = 0..9, all cells), and
  a block 3 wide and 3 high on top of columns x = 5..7 (rows y = 2, 3, 4). Cells are numbered
  row by row from the bottom, left to right: (x, 0) is cell x, (x, 1) is 10 + x, and the block's
  (5..7, 2) are 20..22, (5..7, 3) 23..25, (5..7, 4) 26..28. North is y + 1, east is x + 1.
* **States.** 870 = 29 robot cells x 30 opponent positions (29 cells, or tagged). The header
  gives a count, so states are the integers 0..869: state ``r * 30 + o`` has the robot in cell
  ``r`` and the opponent in cell ``o`` (0..28), or tagged (``o = 29``); the tagged states are
  29, 59, .., 869, and ``P(state % 30 == 29)`` is the probability that the opponent has been
  tagged (``GOAL``). ``order="opponent"`` numbers the same model the other way round, ``o * 29
  + r`` (the tagged states are 841..869: ``P(state >= 841)``); the benchmark times both, since
  a belief that knows the robot's cell spans 30 consecutive indices in the first numbering and
  ~800 in the second (docs/performance.md, "Big models").
* **Actions.** ``north``, ``south``, ``east``, ``west`` move the robot one cell,
  deterministically; a move into a wall (off the map) leaves it where it is. ``tag`` leaves the
  robot where it is.
* **The opponent** moves at the same time as the robot, reacting to the robot's position
  *before* the step: with probability 0.8 it takes one of its compass moves that stay on the map
  and strictly increase its Manhattan distance from the robot (on this map the Manhattan
  distance is the distance along the map), each with the same share 0.8 / k; with 0.2 it stays.
  When no move increases the distance (k = 0, cornered) it stays with probability 1. So the
  two meet in a cell only when they shared one (and moved alike) or the opponent stayed beside
  the robot and the robot stepped onto it.
* **Tag.** ``tag`` in a state where robot and opponent share a cell succeeds with probability 1:
  the opponent becomes tagged (the robot stays in its cell). Anywhere else it fails: the robot
  stays, the opponent moves as above, nothing else happens.
* **Tagged** states are absorbing: every action keeps the state as it is (the game is over).
* **Observations** (30, deterministic, of the successor state, the same for every action):
  ``here`` when the opponent is in the robot's cell or tagged; otherwise the robot's own cell,
  ``c0`` .. ``c28``. The robot always knows its cell unless it sees the opponent.
* **Start.** Robot and opponent independently uniform over the 29 cells: the 841 untagged
  states, 1/841 each (``start exclude:`` the tagged ones).
* **Rewards** (kept by the reader for the writer, used by no solver here): -1 per move, +10 for
  a successful tag, -10 for a failed one, 0 once tagged; discount 0.95.
"""
from __future__ import annotations

import sys
from pathlib import Path

WIDTH = 10
CELLS: tuple[tuple[int, int], ...] = (
    tuple((x, 0) for x in range(WIDTH)) + tuple((x, 1) for x in range(WIDTH))
    + tuple((x, y) for y in (2, 3, 4) for x in (5, 6, 7)))
N_CELLS = len(CELLS)                      # 29
TAGGED = N_CELLS                          # the opponent's "position" once tagged
N_STATES = (N_CELLS + 1) * N_CELLS        # 870
ACTIONS = ("north", "south", "east", "west", "tag")
MOVES = {"north": (0, 1), "south": (0, -1), "east": (1, 0), "west": (-1, 0)}
OBSERVATIONS = tuple(f"c{c}" for c in range(N_CELLS)) + ("here",)
STAY = 0.2
CELL_OF = {xy: c for c, xy in enumerate(CELLS)}


def state(robot: int, opponent: int, order: str = "robot") -> int:
    """The state with the robot in cell ``robot`` and the opponent in ``opponent`` (a cell, or
    ``TAGGED``): ``robot * 30 + opponent`` (``order="robot"``, the default) or ``opponent * 29 +
    robot`` (``order="opponent"``)."""
    if order == "robot":
        return robot * (N_CELLS + 1) + opponent
    if order == "opponent":
        return opponent * N_CELLS + robot
    raise ValueError(f"order must be 'robot' or 'opponent', not {order!r}")


def cells(s: int, order: str = "robot") -> tuple[int, int]:
    """``(robot, opponent)`` of state ``s``: the inverse of ``state``."""
    if order == "robot":
        return divmod(s, N_CELLS + 1)
    opponent, robot = divmod(s, N_CELLS)
    return robot, opponent


def step(cell: int, action: str) -> int:
    """The cell one move from ``cell``; the same cell at a wall (and for ``tag``)."""
    if action not in MOVES:
        return cell
    (x, y), (dx, dy) = CELLS[cell], MOVES[action]
    return CELL_OF.get((x + dx, y + dy), cell)


def distance(a: int, b: int) -> int:
    """Manhattan distance between two cells."""
    (xa, ya), (xb, yb) = CELLS[a], CELLS[b]
    return abs(xa - xb) + abs(ya - yb)


def opponent_moves(opponent: int, robot: int) -> dict[int, float]:
    """The opponent's next cell, ``{cell: probability}``, against the robot in ``robot``."""
    d = distance(opponent, robot)
    away = sorted({n for n in (step(opponent, a) for a in MOVES)
                   if n != opponent and distance(n, robot) > d})
    if not away:
        return {opponent: 1.0}
    out = {n: (1.0 - STAY) / len(away) for n in away}
    out[opponent] = STAY
    return out


def tagged_states(order: str = "robot") -> list[int]:
    """The 29 states in which the opponent is tagged."""
    return sorted(state(r, TAGGED, order) for r in range(N_CELLS))


# The reach spec's atom per numbering: the opponent is tagged.
GOAL = {"robot": f"P(state % {N_CELLS + 1} == {TAGGED})",
        "opponent": f"P(state >= {TAGGED * N_CELLS})"}


def successors(s: int, action: str, order: str = "robot") -> dict[int, float]:
    """``{successor state: probability}`` of state ``s`` under ``action``."""
    robot, opponent = cells(s, order)
    if opponent == TAGGED:
        return {s: 1.0}
    if action == "tag" and opponent == robot:
        return {state(robot, TAGGED, order): 1.0}
    r2 = step(robot, action)
    return {state(r2, o2, order): p for o2, p in opponent_moves(opponent, robot).items()}


def observation(s: int, order: str = "robot") -> str:
    """What the robot sees on arriving in state ``s``."""
    robot, opponent = cells(s, order)
    return "here" if opponent in (robot, TAGGED) else f"c{robot}"


def tag_text(order: str = "robot") -> str:
    """The model as the text of a Cassandra ``.POMDP`` file."""
    tagged = tagged_states(order)
    numbering = ("r*30 + o" if order == "robot" else "o*29 + r")
    lines = ["# Tag (Pineau, Gordon & Thrun 2003), generated by sciltl's bench/tag_model.py:",
             f"# state {numbering}: robot in cell r, opponent in cell o (0..28) or tagged "
             "(o = 29).",
             "discount: 0.95", "values: reward", f"states: {N_STATES}",
             "actions: " + " ".join(ACTIONS), "observations: " + " ".join(OBSERVATIONS),
             "start exclude: " + " ".join(map(str, tagged)), ""]
    for a in ACTIONS:
        for s in range(N_STATES):
            for t, p in sorted(successors(s, a, order).items()):
                lines.append(f"T: {a} : {s} : {t} {p!r}")
    lines.append("")
    lines += [f"O: * : {s} : {observation(s, order)} 1.0" for s in range(N_STATES)]
    lines += ["", "R: * : * : * : * -1", "R: tag : * : * : * -10"]
    lines += [f"R: tag : {state(r, r, order)} : * : * 10" for r in range(N_CELLS)]
    lines += [f"R: * : {s} : * : * 0" for s in tagged]
    return "\n".join(lines) + "\n"


def write_tag(path: str | Path, order: str = "robot") -> Path:
    """Write the ``.POMDP`` file to ``path`` (a folder: ``tag.POMDP`` in it)."""
    path = Path(path)
    if path.is_dir():
        path = path / "tag.POMDP"
    path.write_text(tag_text(order))
    return path


def load_tag(folder: str | Path, order: str = "robot"):
    """The model, written into ``folder`` and read back by ``sciltl.formats.cassandra``."""
    from sciltl.formats.cassandra import load_cassandra

    return load_cassandra(write_tag(folder, order))


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3) or sys.argv[2:] not in ([], ["--opponent-major"]):
        raise SystemExit("usage: python bench/tag_model.py OUT.POMDP [--opponent-major]")
    print(write_tag(sys.argv[1], "opponent" if sys.argv[2:] else "robot"))
