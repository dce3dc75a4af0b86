"""The weights file (DESIGN 9) survives kill -9 of its writer at any moment."""
import json
import os
import random
import signal
import subprocess
import sys
import time

from wmr_adp_control.weights_io import load_weights

WRITER = r"""
import random, sys
from wmr_adp_control.weights_io import save_weights
path = sys.argv[1]
rng = random.Random(int(sys.argv[2]))
k = 0
while True:
    k += 1
    save_weights(path, [k + rng.random() for _ in range(10)], {"k": k})
"""


def test_kill_9_of_the_writer_leaves_the_last_good_weights(tmp_path, source_root):
    path = str(tmp_path / 'weights.json')
    env = dict(os.environ,
               PYTHONPATH=str(source_root) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    rng = random.Random(5)
    last_k = 0
    for trial in range(12):
        proc = subprocess.Popen([sys.executable, '-c', WRITER, path, str(trial)], env=env)
        # Let it write for a while, then kill it in the middle of whatever it is doing.
        deadline = time.monotonic() + 10.0
        while not os.path.exists(path) and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(rng.uniform(0.02, 0.3))
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        weights, meta = load_weights(path)       # raises if the file were torn
        assert len(weights) == 10 and all(w == w for w in weights)
        k = meta['k'] if 'k' in meta else json.load(open(path))['metadata']['k']
        assert all(k <= w < k + 1 for w in weights)  # one consistent write, not a mix
        assert trial == 0 or k >= 1
        last_k = k
    assert last_k >= 1
    leftovers = [f for f in os.listdir(tmp_path) if f != 'weights.json']
    assert len(leftovers) <= 12   # at most one temp file per killed write (never the real file)
