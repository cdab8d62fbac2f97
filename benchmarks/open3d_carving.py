"""Open3D's VoxelGrid.carve_silhouette on the same grid: the second baseline of the
carving benchmark (optional: `pip install -r requirements/bench.txt`)."""
import numpy as np


def available():
    try:
        import open3d  # noqa: F401
    except ImportError:
        return False
    return True


def open3d_carve(masks, cameras, cube_origin, side, n):
    """Carve a dense Open3D voxel grid of n**3 voxels with every silhouette; returns the
    number of voxels left."""
    import open3d as o3d

    h = side / n
    grid = o3d.geometry.VoxelGrid.create_dense(
        origin=np.asarray(cube_origin, dtype=np.float64), color=np.array([1.0, 0.0, 0.0]),
        voxel_size=h, width=side, height=side, depth=side,
    )
    for mask, cam in zip(masks, cameras):
        params = o3d.camera.PinholeCameraParameters()
        H, W = mask.shape
        K = cam.K
        params.intrinsic = o3d.camera.PinholeCameraIntrinsic(W, H, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        ext = np.eye(4)
        ext[:3, :3] = cam.R
        ext[:3, 3] = cam.t
        params.extrinsic = ext
        image = o3d.geometry.Image(np.ascontiguousarray(mask.astype(np.float32)))
        grid.carve_silhouette(image, params, keep_voxels_outside_image=False)
    return len(grid.get_voxels())
