"""From a stroke on the screen to a plane and the objects it hits."""
