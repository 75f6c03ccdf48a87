"""Agents: PPO (Brax-style, jitted end to end)."""
