"""Synthetic broadcast matches: players, rallies, broadcast video and audio, exact truth."""

from courtnav.synth.audio import read_hit_clips, render_audio, write_hit_clips
from courtnav.synth.director import BroadcastPlan, DirectorConfig, Shot, plan_broadcast
from courtnav.synth.players import PlayerParams
from courtnav.synth.rally import MatchScript, generate_match
from courtnav.synth.render import FrameState, MatchplayRenderer, RenderOutput
from courtnav.synth.scenes import CutawayRenderer, dissolve, replay_badge, replay_wipe
from courtnav.synth.styles import STYLES, Style, get_style
from courtnav.synth.writer import MatchSpec, write_match

__all__ = [
    "STYLES",
    "BroadcastPlan",
    "CutawayRenderer",
    "DirectorConfig",
    "FrameState",
    "MatchScript",
    "MatchSpec",
    "MatchplayRenderer",
    "PlayerParams",
    "RenderOutput",
    "Shot",
    "Style",
    "dissolve",
    "generate_match",
    "get_style",
    "plan_broadcast",
    "read_hit_clips",
    "render_audio",
    "replay_badge",
    "replay_wipe",
    "write_hit_clips",
    "write_match",
]
