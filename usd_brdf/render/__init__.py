"""The reference path tracer: USD scene loading, lights, BSDF adapters, the wavefront
integrator on Embree, and the film (OCIO-managed EXR and display output)."""
