"""Small typed records shared by every layer (poses, cameras, frames, episodes) and the
episode trace file's name and reader."""
