"""Pictures for people: episode and run reports (HTML pages, plots, video, tables).

The image primitives they draw with (markers, labels, colourisation, tiled sheets) live
below, in `navprobe.drawing`, shared with memory and mapping."""
