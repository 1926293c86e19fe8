import numpy as np

from photolattice import io as plio


def test_real_frames_read_with_their_shape_and_depth(real_data):
    frame = plio.read_image(real_data / "pegs2" / "Step09-0001.jpg")
    assert frame.shape == (840, 900, 3) and frame.dtype == np.uint8
    # RGB order: the PeGS particles are brightest in red
    assert frame[..., 0].mean() > frame[..., 2].mean()
    circles = plio.read_image(real_data / "pepe_circles" / "test_circles_1.bmp")
    assert circles.shape == (500, 500) and circles.dtype == np.uint8
