"""Room types from the objects that indicate them, and where objects are usually found."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

# Objects that indicate a room type (names: `instruction.OBJECT_WORDS` keys).
ROOM_INDICATORS: dict[str, tuple[str, ...]] = {
    "kitchen": ("stove", "refrigerator", "kitchen_counter", "sink"),
    "bathroom": ("toilet", "bathtub", "shower", "sink"),
    "bedroom": ("bed", "wardrobe", "nightstand"),
    "living_room": ("sofa", "tv_monitor", "coffee_table", "fireplace"),
    "dining_room": ("dining_table",),
    "office": ("desk", "office_chair", "bookshelf"),
    "laundry_room": ("washing_machine",),
    "hallway": (),
}
# Rooms where an ObjectNav target is usually found.
TARGET_ROOMS: dict[str, tuple[str, ...]] = {
    "bed": ("bedroom",),
    "toilet": ("bathroom",),
    "sofa": ("living_room",),
    "tv_monitor": ("living_room", "bedroom"),
    "chair": ("dining_room", "office"),
    "plant": ("living_room",),
    "sink": ("kitchen", "bathroom"),
    "bathtub": ("bathroom",),
    "refrigerator": ("kitchen",),
    "stove": ("kitchen",),
    "desk": ("office",),
}


@dataclass(frozen=True)
class RoomGuess:
    """The most likely room type (None: nothing indicates one) and its indicators seen."""

    room: str | None
    indicators: tuple[str, ...] = ()

    def names(self, room: str) -> bool:
        """Whether the guess is `room`; a room with no objects of its own (a hallway) is
        what a place looks like when nothing around it indicates any room."""
        return self.room == room or (self.room is None and not ROOM_INDICATORS.get(room, ()))

    def text(self) -> str:
        if self.room is None:
            return "unknown room"
        return f"{pretty(self.room)} ({', '.join(pretty(c) for c in self.indicators)})"


def pretty(name: str) -> str:
    """A readable name: `tv_monitor` -> `tv monitor`."""
    return name.replace("_", " ")


def indicators(rooms: Iterable[str]) -> list[str]:
    """The indicator objects of `rooms`, in order, without repeats."""
    return list(dict.fromkeys(c for r in rooms for c in ROOM_INDICATORS.get(r, ())))


def guess_room(categories: Iterable[str]) -> RoomGuess:
    """The room the seen categories indicate best; an indicator shared by k rooms
    weighs 1/k, ties go to the earlier room of `ROOM_INDICATORS`."""
    seen = set(categories)
    best, best_score = RoomGuess(None), 0.0
    for room, objects in ROOM_INDICATORS.items():
        present = tuple(c for c in objects if c in seen)
        score = sum(1.0 / _rooms_with(c) for c in present)
        if score > best_score:
            best, best_score = RoomGuess(room, present), score
    return best


def _rooms_with(category: str) -> int:
    return sum(category in objects for objects in ROOM_INDICATORS.values())
