/* What the trot controller knows of the ground (the Python reference
 * tests/controller/reference/terrain.py): the least-squares plane z = a + b x + c y through the
 * feet's last contact points, all vectors world frame. */
#ifndef QC_TERRAIN_H
#define QC_TERRAIN_H

#include <stdint.h>

/* below this determinant (m^4) the contact points are too close to a line to give a slope */
#define QC_MIN_SPREAD 1e-8

/* least-squares plane (a, b, c) through n points (x, y, z) (row-major n x 3, m); the level
 * plane at their mean height if they (nearly) lie on a line */
void qc_fit_plane(const double *points, int n, double plane[3]);
/* the feet that have contact now and had none at the last sample (flags into is_new); had is
 * updated to contact; returns how many */
int qc_new_touchdowns(int32_t *had, const int32_t *contact, int n, int32_t *is_new);
/* height of the plane at world (x, y) (m) */
double qc_plane_height(const double plane[3], double x, double y);
/* potential energy (J) the CoM gains over period (s) at v_com (m/s): weight (N) x the rise */
double qc_climb_energy(const double plane[3], const double com[3], const double v_com[3],
                       double period, double weight);
/* unit upward normal of the plane */
void qc_plane_normal(const double plane[3], double n[3]);
/* roll and pitch (rad) of a body lying parallel to the plane at the heading (cos, sin) */
void qc_plane_attitude(const double plane[3], double cos_yaw, double sin_yaw, double *roll,
                       double *pitch);
/* force (N) with its part tangential to n limited to mu (normal part + carried); in place */
void qc_inside_cone(double force[3], const double n[3], double mu, double carried);

#endif
