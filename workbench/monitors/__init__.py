"""Monitors: the terminal's own judgement of its state — the transmit decision (``mute``) — made
from what it knows, after every other stage of the plant step."""
