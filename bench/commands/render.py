"""`videodrive render`: an annotated mp4 of one agent episode (the paper's Figure 1 look)."""

from __future__ import annotations

import argparse
from pathlib import Path

from videodrive.agents import AGENTS, make_agent
from videodrive.bench.harness import make_env
from videodrive.envs.video_io import VideoWriter


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("render", help="play one episode and write the annotated frames to an mp4")
    p.add_argument("video", help="video path or synthetic:<scenario>")
    p.add_argument("-o", "--output", type=Path, required=True, help="mp4 to write")
    p.add_argument("--agent", default="intelligent", choices=sorted(AGENTS), help="agent to play (default: intelligent)")
    p.add_argument("--mode", default="test", choices=["train", "test"], help="test: whole video, fixed init (default); train: one random train chunk")
    p.add_argument("--seed", type=int, default=0, help="seed of the env and the agent")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps")
    p.add_argument("--fps", type=float, default=10.0, help="frame rate of the written mp4")
    p.add_argument("--cache-dir", type=Path, default=None, help="perception cache directory")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    env = make_env(args.video, args.mode, args.cache_dir, render_mode="rgb_array")
    agent = make_agent(args.agent, env.unwrapped, seed=args.seed)
    obs, info = env.reset(seed=args.seed)
    first = env.render()
    total, steps = 0.0, 0
    with VideoWriter(args.output, args.fps, (first.shape[1], first.shape[0])) as out:
        out.write(first)
        done = False
        while not done and (args.max_steps is None or steps < args.max_steps):
            obs, reward, terminated, truncated, info = env.step(agent.predict(obs))
            total += float(reward)
            steps += 1
            done = terminated or truncated
            out.write(env.render())
    env.close()
    print(f"wrote {args.output}: {steps} steps, frames {info['frame']}, total reward {total:.2f}, end: {info['termination']}")
    return 0
