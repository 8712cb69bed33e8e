"""Writers: the 11-column machine CSV, JSON reports, atomic replacement."""

import json
import os
import stat

import numpy as np
import pytest

from freecad_micropattern.engine.errors import MicroPatternError
from freecad_micropattern.engine.machine import CSV_COLUMNS
from thesis_reference import solve_thesis
from freecad_micropattern.engine.writers import (atomic_write, check_writable, encode_rows,
                                                 read_machine_csv, write_json,
                                                 write_machine_csv)


def sample(n=500, seed=0, scale=100.0):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-scale, scale, size=(n, 3))
    nv = rng.normal(size=(n, 3))
    nv /= np.linalg.norm(nv, axis=1)[:, None]
    return p, nv, solve_thesis(p, nv)


def write_sample(path, n=500, **kwargs):
    p, nv, res = sample(n)
    write_machine_csv(path, res.machine_xyz, res.b_deg, res.a_deg, p, nv, **kwargs)
    return np.hstack([res.machine_xyz, res.b_deg[:, None], res.a_deg[:, None], p, nv])


def test_header_and_eleven_columns(tmp_path):
    path = tmp_path / "part_Results.csv"
    ref = write_sample(path)
    lines = path.read_text().splitlines()
    assert lines[0] == ("machine_x,machine_y,machine_z,b_deg,a_deg,"
                        "x,y,z,nx,ny,nz")
    assert len(lines) == 501
    assert all(len(line.split(",")) == 11 for line in lines[1:])
    names, data = read_machine_csv(path)
    assert names == list(CSV_COLUMNS)
    assert data.shape == (500, 11)
    assert np.abs(data - ref).max() < 1e-9


def test_no_header_is_the_bare_thesis_layout(tmp_path):
    path = tmp_path / "bare.csv"
    ref = write_sample(path, header=False)
    first = path.read_text().splitlines()[0]
    assert not first[0].isalpha()
    assert [float(v) for v in first.split(",")] == pytest.approx(ref[0].tolist(), abs=1e-9)
    names, data = read_machine_csv(path)
    assert names == list(CSV_COLUMNS)
    assert np.abs(data - ref).max() < 1e-9


def test_extra_columns(tmp_path):
    path = tmp_path / "extra.csv"
    p, nv, res = sample(10)
    write_machine_csv(path, res.machine_xyz, res.b_deg, res.a_deg, p, nv,
                      extra_columns={"face": np.arange(10) % 3, "row": np.arange(10)})
    names, data = read_machine_csv(path)
    assert names == list(CSV_COLUMNS) + ["face", "row"]
    assert data[:, 11].tolist() == (np.arange(10) % 3).tolist()
    assert path.read_text().splitlines()[2].endswith(",1,1")


def test_mismatched_columns_are_refused(tmp_path):
    p, nv, res = sample(10)
    with pytest.raises(MicroPatternError, match="differ in length"):
        write_machine_csv(tmp_path / "x.csv", res.machine_xyz, res.b_deg[:5], res.a_deg, p, nv)
    assert not (tmp_path / "x.csv").exists()


def test_number_text_round_trips_to_1e_9_mm():
    rng = np.random.default_rng(1)
    values = np.concatenate([
        rng.uniform(-1, 1, 2000), rng.uniform(-1e3, 1e3, 2000), rng.uniform(-1e5, 1e5, 2000),
        rng.normal(size=2000) * 1e-6, [0.0, -0.0, 1e-17, -1e-17, 0.35, 25.0, -12.5, 99999999.0],
    ])
    table = np.resize(values, (len(values) // 11 + 1) * 11).reshape(-1, 11)
    text = encode_rows(table).decode("ascii")
    back = np.array([[float(v) for v in line.split(",")] for line in text.splitlines()])
    assert back.shape == table.shape
    assert np.abs(back - table).max() <= 6e-11


def test_number_text_is_short_and_clean():
    row = np.array([[0.0, -0.0, -1e-17, 25.0, 0.35, -12.5, 1e7, 0.1 + 0.2, -4e-11, -6e-11, 3.0]])
    assert encode_rows(row) == b"0,0,0,25,0.35,-12.5,10000000,0.3,0,-0.0000000001,3\n"


def test_large_and_non_finite_values_fall_back():
    row = np.array([[np.nan, np.inf, -np.inf, 1e9, -1e8, 1.5, 0, 0, 0, 0, 0]])
    text = encode_rows(row).decode()
    vals = [float(v) for v in text.strip().split(",")]
    assert np.isnan(vals[0]) and vals[1] == np.inf and vals[2] == -np.inf
    assert vals[3:6] == [1e9, -1e8, 1.5]


def test_a_million_rows_encode_and_read_back():
    # (how long it takes is make bench's business: section "whole call", the CLI's CSV)
    table = np.random.default_rng(2).normal(size=(1_000_000, 11)) * 50
    data = encode_rows(table)
    assert data.count(b"\n") == 1_000_000
    back = np.array([[float(v) for v in line.split(b",")]
                     for line in data.splitlines()[::997]])
    assert np.abs(back - table[::997]).max() <= 5e-11


def _numpy_bytes(table):
    from freecad_micropattern.engine import writers

    block = writers._BLOCK_ROWS
    return b"".join(writers._encode_fixed(table[s:s + block]) for s in range(0, len(table), block))


def test_the_compiled_encoder_writes_the_numpy_encoders_bytes(monkeypatch):
    from freecad_micropattern.engine import Settings, fixed_text, pattern, read_mesh, writers

    if not fixed_text.available():
        pytest.skip("numba is not installed")
    rng = np.random.default_rng(4)
    edge = np.array([0.0, -0.0, 1e-11, -1e-11, 4.9999e-11, 5e-11, -5e-11, 1.5e-10, 2.5e-10,
                     99999999.99999999, -99999999.9999999, 1.0, -1.0, 0.5, 123.456,
                     -7.00000000005, 1e7, 12345678.0, 0.1, 1e-10, -1e-10, 3.0000000001])
    table = np.vstack([np.resize(edge, (40, 11)),
                       rng.normal(size=(30_000, 11)) * np.array([1e-6, 1e-3, 1, 10, 1e3, 1e6,
                                                                 1e7, 90, 180, 1, 1])])
    assert len(table) >= writers.COMPILED_FROM_ROWS
    assert encode_rows(table) == _numpy_bytes(table)
    # the product's own output: the machine table of the bundled glass patterned by the CLI's
    # defaults (the compiled encoder splits it between the cores)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    r = pattern(read_mesh(os.path.join(root, "resources", "samples", "glass.stl")),
                Settings(pitch=0.3), quality=False)
    res = solve_thesis(r.points, r.normals)
    _, glass = writers.machine_table(res.machine_xyz, res.b_deg, res.a_deg, r.points, r.normals)
    assert len(glass) > fixed_text.PARALLEL_FROM
    assert encode_rows(glass) == _numpy_bytes(glass)
    # a large table with one value the fixed encoder cannot write is encoded as before:
    # block by block in numpy, that value's block by repr (chunks of 3 blocks: numpy alone)
    table[20_000, 3] = np.nan
    text = encode_rows(table)
    assert text.splitlines()[20_000].split(b",")[3] == b"nan"
    assert text == b"".join(writers.encode_rows(table[s:s + 3 * writers._BLOCK_ROWS])
                            for s in range(0, len(table), 3 * writers._BLOCK_ROWS))


def test_write_rows_streams_the_encoders_bytes_block_by_block():
    """A table of several blocks written by :func:`writers.write_rows` (the compiled blocks
    from buffers kept between blocks, a block holding a NaN by the numpy and repr path) is
    the bytes ``encode_rows`` gives block by block, and the buffers are made once."""
    import io

    from freecad_micropattern.engine import fixed_text, writers

    block = 16 * writers._BLOCK_ROWS
    table = np.random.default_rng(9).normal(size=(2 * block + 777, 11)) * 80.0
    table[block + 5, 2] = np.nan
    sink = io.BytesIO()
    writers.write_rows(sink, table)
    expected = b"".join(writers.encode_rows(table[s:s + block])
                        for s in range(0, len(table), block))
    assert sink.getvalue() == expected
    assert expected.splitlines()[block + 5].split(b",")[2] == b"nan"
    if fixed_text.available():
        buffers = []
        first = b"".join(fixed_text.encode_pieces(table[:block], buffers))
        made = [b.ctypes.data for b in buffers]
        again = b"".join(fixed_text.encode_pieces(table[-block:], buffers))
        assert [b.ctypes.data for b in buffers] == made         # reused, not made again
        assert first == _numpy_bytes(table[:block]) and again == _numpy_bytes(table[-block:])


def test_atomic_write_keeps_the_old_file_when_the_writer_raises(tmp_path):
    path = tmp_path / "out.csv"
    path.write_text("good old content\n")

    def broken(handle):
        handle.write("half a row,")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        atomic_write(path, broken)
    assert path.read_text() == "good old content\n"
    assert sorted(os.listdir(tmp_path)) == ["out.csv"]        # no temporary file left


def test_machine_csv_failure_keeps_the_old_file(tmp_path):
    path = tmp_path / "out.csv"
    path.write_text("keep me\n")
    p, nv, res = sample(10)
    with pytest.raises(MicroPatternError):
        write_machine_csv(path, res.machine_xyz, res.b_deg, res.a_deg, p[:3], nv)
    assert path.read_text() == "keep me\n"
    assert sorted(os.listdir(tmp_path)) == ["out.csv"]


def test_atomic_write_replaces_and_gets_normal_permissions(tmp_path):
    path = tmp_path / "new.json"
    atomic_write(path, lambda h: h.write("one"))
    assert path.read_text() == "one"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o666 & ~umask
    os.chmod(path, 0o640)
    atomic_write(path, lambda h: h.write(b"two"), mode="wb")
    assert path.read_bytes() == b"two"
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o640


def test_check_writable_messages(tmp_path):
    a_file = tmp_path / "part.stl"
    a_file.write_text("x")
    with pytest.raises(MicroPatternError, match="does not exist"):
        check_writable(tmp_path / "missing" / "out.csv")
    with pytest.raises(MicroPatternError, match="part.stl is a file, not a folder|"
                                                "part.stl is not a folder"):
        check_writable(a_file / "out.csv")
    with pytest.raises(MicroPatternError, match="is a file, not a folder"):
        check_writable(a_file / "deeper" / "out.csv")
    with pytest.raises(MicroPatternError, match="it is a folder"):
        check_writable(tmp_path)
    with pytest.raises(MicroPatternError, match="/proc/x"):
        check_writable("/proc/x/out.csv")
    with pytest.raises(MicroPatternError, match="cannot write /proc/out.csv"):
        check_writable("/proc/out.csv")
    assert check_writable(tmp_path / "ok.csv") == str(tmp_path / "ok.csv")
    assert sorted(os.listdir(tmp_path)) == ["part.stl"]       # the probe is gone


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only folders")
def test_read_only_folder(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(MicroPatternError, match="cannot be created"):
            check_writable(folder / "out.csv")
    finally:
        folder.chmod(0o700)


def test_writers_refuse_an_unwritable_folder():
    p, nv, res = sample(3)
    with pytest.raises(MicroPatternError, match="does not exist"):
        write_machine_csv("/proc/x/out.csv", res.machine_xyz, res.b_deg, res.a_deg, p, nv)
    with pytest.raises(MicroPatternError, match="does not exist"):
        write_json("/proc/x/out.json", {})


def test_write_json_converts_numpy_types(tmp_path):
    path = tmp_path / "r.json"
    obj = {"n": np.int64(3), "x": np.float32(0.5), "ok": np.bool_(True), "arr": np.eye(2),
           "t": (1, 2), "bad": float("nan"), "inf": np.inf, "nested": [{"v": np.arange(3)}],
           "text": "A = 63.2°", "path": tmp_path}
    write_json(path, obj)
    back = json.loads(path.read_text(encoding="utf-8"))
    assert back == {"n": 3, "x": 0.5, "ok": True, "arr": [[1.0, 0.0], [0.0, 1.0]], "t": [1, 2],
                    "bad": None, "inf": None, "nested": [{"v": [0, 1, 2]}],
                    "text": "A = 63.2°", "path": str(tmp_path)}


def test_write_json_failure_keeps_the_old_file(tmp_path):
    path = tmp_path / "r.json"
    path.write_text('{"old": true}')

    class Unserialisable:
        def __str__(self):
            raise RuntimeError("no text")

    with pytest.raises(RuntimeError):
        write_json(path, {"x": Unserialisable()})
    assert path.read_text() == '{"old": true}'
    assert sorted(os.listdir(tmp_path)) == ["r.json"]


def test_read_machine_csv_of_an_empty_table(tmp_path):
    path = tmp_path / "empty.csv"
    z = np.zeros((0, 3))
    write_machine_csv(path, z, np.zeros(0), np.zeros(0), z, z)
    names, data = read_machine_csv(path)
    assert names == list(CSV_COLUMNS) and data.shape == (0, 11)


def test_machine_and_writers_import_without_freecad():
    import subprocess
    import sys

    code = ("import sys; import freecad_micropattern.engine.writers, "
            "freecad_micropattern.engine.machine; "
            "assert 'FreeCAD' not in sys.modules and 'Part' not in sys.modules")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    subprocess.run([sys.executable, "-c", code], cwd=root, check=True)


def test_a_run_killed_during_a_write_leaves_a_temporary_the_next_run_removes(tmp_path):
    """kill -9 while a large CSV is written: the old file stays whole, the temporary file left
    is named for the file and the dead process, and the next write of that file removes it
    (a live writer's temporary is left alone)."""
    import signal
    import subprocess
    import sys

    target = tmp_path / "big.csv"
    target.write_text("the earlier result\n")
    script = ("import sys, time\n"
              "from freecad_micropattern.engine.writers import atomic_write\n"
              "def slow(handle):\n"
              "    handle.write('x' * 1000000)\n"
              "    handle.flush()\n"
              "    print('writing', flush=True)\n"
              "    time.sleep(60)\n"
              "atomic_write(sys.argv[1], slow)\n")
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.Popen([sys.executable, "-c", script, str(target)], stdout=subprocess.PIPE,
                            text=True, env=dict(os.environ, PYTHONPATH=repo))
    assert proc.stdout.readline().strip() == "writing"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    left = [n for n in os.listdir(str(tmp_path)) if n != "big.csv"]
    assert len(left) == 1 and left[0].startswith(".big.csv.pid%d." % proc.pid)
    assert left[0].endswith(".tmp") and target.read_text() == "the earlier result\n"
    mine = tmp_path / (".big.csv.pid%d.keep.tmp" % os.getpid())      # a live writer's
    mine.write_text("in progress")
    atomic_write(str(target), lambda h: h.write("the new result\n"))
    assert sorted(os.listdir(str(tmp_path))) == sorted(["big.csv", mine.name])
    assert target.read_text() == "the new result\n"


def test_temporaries_are_told_apart_by_their_lock_not_only_their_pid(tmp_path):
    """In a container or a chroot with its own PID namespace every run can have the same pid
    (the Debian 13 root runs each as pid 9), and a dead run's pid can be a live process of
    another namespace: a killed run's temporary that carries a live pid was never removed
    (71 MB left), and one that carries a dead pid could belong to a run still writing.  A
    writer holds a lock on its temporary until it is renamed; a temporary nobody holds goes
    once its pid is gone or it is older than a few seconds, a held one stays."""
    import subprocess
    import sys

    from freecad_micropattern.engine import temp_files

    target = tmp_path / "part.csv"
    # a killed run's, with this (live) process' pid, nobody holding it, a minute old
    left = tmp_path / (".part.csv.pid%d.abcd.tmp" % os.getpid())
    left.write_text("x" * 1000)
    os.utime(str(left), (left.stat().st_mtime - 60,) * 2)
    # a run still writing, whose pid is dead here (another namespace's): it holds its lock
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    held = tmp_path / (".part.csv.pid%s.efgh.tmp" % dead)
    held.write_text("in progress")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, sys, time\n"
         "f = open(sys.argv[1])\nfcntl.flock(f, fcntl.LOCK_EX)\n"
         "print('held', flush=True)\ntime.sleep(60)\n", str(held)],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        atomic_write(str(target), lambda h: h.write("new\n"))
        assert sorted(os.listdir(str(tmp_path))) == sorted(["part.csv", held.name])
    finally:
        holder.kill()
        holder.wait()
    # its writer gone, the lock goes with it, and the next write clears the file
    assert temp_files.remove_stale_temporaries(str(target), str(tmp_path)) == 1
    assert os.listdir(str(tmp_path)) == ["part.csv"]
    # while a write is under way its own temporary is held
    seen = []

    def write(handle):
        name = [n for n in os.listdir(str(tmp_path)) if n.endswith(".tmp")][0]
        seen.append(temp_files._held(str(tmp_path / name)))
        handle.write("again\n")

    atomic_write(str(target), write)
    assert seen == [True] and target.read_text() == "again\n"
