# The child side of cvc's gymnasium bridge (protocol 1): serves one gymnasium environment over
# stdin/stdout. Shipped inside the cvc binary and run as `python -c <this file> <request JSON>`;
# the framing is documented in src/rl/env/bridge.rs (module doc) and docs/environments.md.
#
# Frames from this process: tag (1 byte) + payload length (u32 little-endian) + payload.
#   b"J" JSON (UTF-8): the hello/spec frame, and `{"ok": true}` answers
#   b"O" observation: obs_len float64 (little-endian)
#   b"T" transition: obs_len float64, reward float64, flags u8 (1 terminated, 2 truncated,
#        4 generator words follow, 8 the generator cannot be saved); with 4: u32 count, count u64
#   b"E" JSON error: {"kind", "type", "message", "traceback"}
# Requests to this process: one opcode byte, then a fixed payload.
#   b"R" reset: u8 (1 = seeded), u64 seed       -> O
#   b"S" step: i64 index (Discrete) or action_len float64 (Box) -> T
#   b"P" set generator state: u32 count, count u64 -> J
#   b"Q" quit (also on end of input)
import json
import os
import struct
import sys
import traceback

PROTOCOL = 1
HEADER = struct.Struct("<BI")
RESET = struct.Struct("<BQ")
U32 = struct.Struct("<I")
I64 = struct.Struct("<q")
REWARD_FLAGS = struct.Struct("<dB")
# Generator words: tag "PCG64" + format 1, then state and inc as (high, low) u64 halves, then
# the buffered-32-bit-output pair numpy keeps next to the 128-bit state.
PCG64_TAG = 0x5043_4736_3400_0001
MASK64 = (1 << 64) - 1

# The protocol owns file descriptor 1; anything the environment prints goes to stderr instead.
proto_out = os.fdopen(os.dup(1), "wb", buffering=0)
os.dup2(2, 1)
sys.stdout = sys.stderr
proto_in = sys.stdin.buffer


def send(tag, payload):
    proto_out.write(HEADER.pack(tag, len(payload)) + payload)


def send_json(tag, value):
    send(tag, json.dumps(value, allow_nan=False).encode("utf-8"))


def send_error(kind, message, exc=None):
    send_json(
        ord("E"),
        {
            "kind": kind,
            "type": type(exc).__name__ if exc is not None else "",
            "message": message,
            "traceback": traceback.format_exc() if exc is not None else "",
        },
    )


def read_exact(n):
    data = proto_in.read(n)
    if data is None or len(data) != n:
        sys.exit(0)  # the parent closed our input: it is gone or done with us
    return data


def number(x):
    # JSON has no infinities: they travel as strings.
    x = float(x)
    if x != x:
        return "nan"
    if x in (float("inf"), float("-inf")):
        return "inf" if x > 0 else "-inf"
    return x


def describe(space, spaces, np):
    if isinstance(space, spaces.Discrete):
        return {"type": "discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.Box):
        low = np.asarray(space.low, dtype=np.float64).reshape(-1)
        high = np.asarray(space.high, dtype=np.float64).reshape(-1)
        return {
            "type": "box",
            "shape": [int(d) for d in space.shape],
            "dtype": str(space.dtype),
            "low": [number(v) for v in low],
            "high": [number(v) for v in high],
        }
    return {"type": "other", "class": type(space).__name__, "repr": str(space)}


def main():
    request = json.loads(sys.argv[1])
    try:
        import gymnasium as gym
        import numpy as np
        from gymnasium import spaces
    except ImportError as exc:
        send_error("no_gymnasium", str(exc), exc)
        return
    if request.get("protocol") != PROTOCOL:
        send_error("protocol", "bridge script speaks protocol %d, parent asked for %r"
                   % (PROTOCOL, request.get("protocol")))
        return
    kwargs = {}
    if request.get("max_episode_steps") is not None:
        kwargs["max_episode_steps"] = int(request["max_episode_steps"])
    try:
        env = gym.make(request["id"], **kwargs)
    except Exception as exc:  # gymnasium's own message names what is wrong with the id
        send_error("make", str(exc), exc)
        return
    spec = env.spec
    obs_space, act_space = env.observation_space, env.action_space
    send_json(
        ord("J"),
        {
            "protocol": PROTOCOL,
            "id": request["id"],
            "gymnasium": gym.__version__,
            "numpy": np.__version__,
            "python": "%d.%d.%d" % sys.version_info[:3],
            "executable": sys.executable,
            "observation": describe(obs_space, spaces, np),
            "action": describe(act_space, spaces, np),
            "max_episode_steps": None if spec is None else spec.max_episode_steps,
            "reward_threshold": None if spec is None or spec.reward_threshold is None
            else number(spec.reward_threshold),
        },
    )
    serve(env, obs_space, act_space, spaces, np)


def serve(env, obs_space, act_space, spaces, np):
    if isinstance(obs_space, spaces.Discrete):
        obs_start = int(obs_space.start)

        def encode_obs(obs):
            return struct.pack("<d", float(int(obs) - obs_start))
    elif not isinstance(obs_space, spaces.Box):
        # The parent refuses such a space after the hello; never served.
        return
    else:
        obs_len = int(np.prod(obs_space.shape))

        def encode_obs(obs):
            flat = np.asarray(obs, dtype=np.float64).reshape(-1)
            if flat.size != obs_len:
                raise ValueError("observation has %d values, the space says %d" % (flat.size, obs_len))
            return flat.tobytes()

    if isinstance(act_space, spaces.Discrete):
        act_start = int(act_space.start)
        act_bytes = 8

        def decode_action(raw):
            return act_start + I64.unpack(raw)[0]
    elif not isinstance(act_space, spaces.Box):
        return
    else:
        act_shape = act_space.shape
        act_dtype = act_space.dtype
        act_bytes = 8 * int(np.prod(act_shape))

        def decode_action(raw):
            # The trainer's f64 action, rounded to the space's dtype (float32 for classic control).
            return np.frombuffer(raw, dtype="<f8").astype(act_dtype).reshape(act_shape)

    while True:
        op = proto_in.read(1)
        if not op or op == b"Q":
            return
        if op == b"R":
            seeded, seed = RESET.unpack(read_exact(RESET.size))
            try:
                obs, _info = env.reset(seed=seed if seeded else None)
                send(ord("O"), encode_obs(obs))
            except Exception as exc:
                send_error("reset", str(exc), exc)
        elif op == b"S":
            raw = read_exact(act_bytes)
            try:
                obs, reward, terminated, truncated, _info = env.step(decode_action(raw))
                flags = (1 if terminated else 0) | (2 if truncated else 0)
                tail = b""
                if flags:
                    # The episode ended: the generator state a checkpoint between episodes needs.
                    try:
                        tail = generator_words(env)
                        flags |= 4
                    except Exception:
                        flags |= 8
                send(ord("T"), encode_obs(obs) + REWARD_FLAGS.pack(float(reward), flags) + tail)
            except Exception as exc:
                send_error("step", str(exc), exc)
        elif op == b"P":
            (count,) = U32.unpack(read_exact(U32.size))
            words = struct.unpack("<%dQ" % count, read_exact(8 * count))
            try:
                set_generator_words(env, words)
                send_json(ord("J"), {"ok": True})
            except Exception as exc:
                send_error("rng", str(exc), exc)
        else:
            send_error("protocol", "unknown request opcode %r" % op)
            return


def generator_words(env):
    state = env.unwrapped.np_random.bit_generator.state
    if state.get("bit_generator") != "PCG64":
        raise ValueError("np_random uses %s; checkpoints support PCG64 (gymnasium's seeding)"
                         % state.get("bit_generator"))
    s, inc = state["state"]["state"], state["state"]["inc"]
    words = [PCG64_TAG, s >> 64, s & MASK64, inc >> 64, inc & MASK64,
             int(state["has_uint32"]), int(state["uinteger"])]
    return U32.pack(len(words)) + struct.pack("<%dQ" % len(words), *words)


def set_generator_words(env, words):
    if len(words) != 7 or words[0] != PCG64_TAG:
        raise ValueError("expected 7 words starting with the PCG64 tag, got %d" % len(words))
    generator = env.unwrapped.np_random
    if generator.bit_generator.state.get("bit_generator") != "PCG64":
        raise ValueError("np_random is not PCG64")
    generator.bit_generator.state = {
        "bit_generator": "PCG64",
        "state": {"state": (words[1] << 64) | words[2], "inc": (words[3] << 64) | words[4]},
        "has_uint32": int(words[5]),
        "uinteger": int(words[6]),
    }


main()
