"""First hits of rays against a triangle mesh (Warp's BVH), for the synthetic-scene simulator.

NumPy twin: roadreg.kernels.reference.first_hit.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def first_hit(
    mesh: wp.uint64,
    origins: wp.array(dtype=wp.vec3),
    dirs: wp.array(dtype=wp.vec3),
    max_t: float,
    t_out: wp.array(dtype=float),
    face_out: wp.array(dtype=wp.int32),
    bary_out: wp.array(dtype=wp.vec2),
):
    """Distance along the unit ray, face index (-1: no hit) and barycentrics (u, v).

    The hit point is u * v0 + v * v1 + (1 - u - v) * v2 of the face's vertices.
    """
    i = wp.tid()
    q = wp.mesh_query_ray(mesh, origins[i], dirs[i], max_t)
    if q.result:
        t_out[i] = q.t
        face_out[i] = q.face
        bary_out[i] = wp.vec2(q.u, q.v)
    else:
        t_out[i] = -1.0
        face_out[i] = -1
        bary_out[i] = wp.vec2(0.0, 0.0)
