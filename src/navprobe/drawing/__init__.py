"""Image primitives below every layer that draws: markers, labels, boxes and paths
(`marks`), frame colourisation, view labels and tiled sheets (`frames`).

Imports only numpy, OpenCV and Pillow, so memory, mapping, viz and the CLI can all
draw with the same primitives without importing one another.
"""
