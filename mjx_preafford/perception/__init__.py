"""The virtual depth camera, its segmented point clouds, real depth images turned into the same clouds, and actions in a cloud's frame."""
