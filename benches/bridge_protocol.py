# Child-side cost of one CartPole-v1 step answer and request: a JSON line against the
# gymnasium bridge's binary frame (protocol 1), and gymnasium's own step. Run with the
# interpreter that has gymnasium: $CVC_PYTHON benches/bridge_protocol.py
import json, struct, timeit
import numpy as np, gymnasium as gym
env = gym.make("CartPole-v1"); obs, _ = env.reset(seed=0)
hdr = struct.Struct("<BI"); rf = struct.Struct("<dB")
def binary():
    p = np.asarray(obs, dtype=np.float64).reshape(-1).tobytes() + rf.pack(1.0, 0)
    return hdr.pack(84, len(p)) + p
def jsonl():
    return (json.dumps({"obs": [float(v) for v in obs], "reward": 1.0, "terminated": False, "truncated": False}) + "\n").encode()
def binary_req():
    return struct.unpack("<q", b"\x01\x00\x00\x00\x00\x00\x00\x00")[0]
def json_req():
    return json.loads(b'{"action": 1}\n')["action"]
def step():
    env.step(1); 
n = 200000
for name, f in [("binary answer", binary), ("json answer", jsonl), ("binary request", binary_req), ("json request", json_req)]:
    t = min(timeit.repeat(f, number=n, repeat=5)) / n
    print(f"{name}: {t*1e6:.2f} us")
env.reset(seed=0)
def step_reset():
    o, r, te, tr, _ = env.step(1)
    if te or tr: env.reset()
t = min(timeit.repeat(step_reset, number=n, repeat=5)) / n
print(f"gymnasium CartPole-v1 step (wrappers included): {t*1e6:.2f} us")
