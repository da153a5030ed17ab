// Packed rows, as lighting.py / lights.py lay them out (one R32F texel per field).
// Light row (LIGHT_FIELDS = 21): TYPE, POS xyz, DIR xyz, AMB rgb, DIF rgb, SPE rgb, ATT abc, COS_CUTOFF, SPOT_EXP
#define DIRECTIONAL 0
#define POINT 1
#define SPOT 2
#define TYPE 0
#define POS 1
#define DIR 4
#define AMB 7
#define DIF 10
#define SPE 13
#define ATT 16
#define COS_CUTOFF 19
#define SPOT_EXP 20
// Material row (MAT_FIELDS = 15): KA rgb, KD rgb, KS rgb, SHININESS, KE rgb, DIFFUSE_MAP, NORMAL_MAP
#define KA 0
#define KD 3
#define KS 6
#define SHININESS 9
#define KE 10
#define DIFFUSE_MAP 13
#define NORMAL_MAP 14
