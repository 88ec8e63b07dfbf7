// The arm of red_blocks.xml: closed-form inverse kinematics with the tool pointing down, and
// trajectories as a queue of segments (joint-space or straight-line Cartesian, min-jerk timed,
// markers for grasp and release) that feed the position actuators.

#ifndef VF_SIM_ARM_H_
#define VF_SIM_ARM_H_

#include "vfsim.h"

#define VF_ARM_NJ     4   // joints j0..j3
#define VF_ARM_MAXSEG 16  // segments in one trajectory

// Geometry of red_blocks.xml (checked against the model by vf_armInit).
#define VF_ARM_SHOULDER_Z 0.55  // shoulder joint height [m]
#define VF_ARM_L1         0.45  // upper arm [m]
#define VF_ARM_L2         0.45  // forearm [m]
#define VF_ARM_L3         0.12  // wrist joint to tool tip [m]

typedef enum {
    VF_SEG_JOINT = 0,  // joint-space move to the IK solution of the goal
    VF_SEG_LINE,       // straight tool-tip line to the goal (IK every tick)
    VF_SEG_MARK,       // reached when the previous motion is done: reports its tag
    VF_SEG_SETTLE      // wait for the joints to settle on the reference
} vfSegKind;

typedef struct {
    vfSegKind kind;  // segment kind
    double goal[3];  // tool-tip goal [m] (JOINT, LINE)
    double speed;    // [rad/s] (JOINT) or [m/s] (LINE)
    int tag;         // marker tag (MARK)
} vfSeg;

typedef struct {
    int qadr[VF_ARM_NJ];                  // qpos addresses of j0..j3
    int dof[VF_ARM_NJ];                   // dof addresses
    int act[VF_ARM_NJ];                   // actuators a0..a3
    int tip;                              // site "tip"
    int hand;                             // body "hand"
    int nseg;                             // queued segments
    int iseg;                             // current segment
    double t0;                            // start time of the current segment [s]
    double T;                             // its duration [s]
    double q0[VF_ARM_NJ], q1[VF_ARM_NJ];  // joint start and goal (JOINT)
    double p0[3];                         // tip start (LINE)
    double qref[VF_ARM_NJ];               // current position reference
    int started;                          // current segment initialised
    vfSeg seg[VF_ARM_MAXSEG];
} vfArm;

// Find the arm in m and check its geometry against the constants. VF_OK or VF_EMODEL.
int vf_armInit(vfArm* a, const mjModel* m, char* err, int err_sz);

// Tool-tip position of joint angles q (tool pointing down when q1+q2+q3 = pi).
void vf_armFK(const double q[VF_ARM_NJ], double p[3]);

// Joint angles that put the tool tip at p pointing straight down, elbow up; near is the
// current yaw (the solution closest to it is chosen). 0, or -1 if out of reach or limits.
int vf_armIK(const double p[3], double near_yaw, double q[VF_ARM_NJ]);

// Empty the queue; the reference stays where it is.
void vf_armClear(vfArm* a);

// Queue segments; -1 when the queue is full or the goal is out of reach.
int vf_armJoint(vfArm* a, const double p[3], double speed);
int vf_armLine(vfArm* a, const double p[3], double speed);
int vf_armMark(vfArm* a, int tag);
int vf_armSettle(vfArm* a);

// Put the arm kinematically at q (qpos, qvel = 0, reference = q); for set-up and datasets.
void vf_armSet(vfArm* a, const mjModel* m, mjData* d, const double q[VF_ARM_NJ]);

// Advance at time t: write the actuator references. Returns VF_RUNNING, VF_DONE (queue empty),
// a marker tag > 1 when a MARK is reached (tags are 2, 3, ...), or VF_E_MOTION with a reason.
int vf_armUpdate(vfArm* a, const mjModel* m, mjData* d, char* reason, int reason_sz);

// Tool-tip position now (site "tip").
void vf_armTip(const vfArm* a, const mjData* d, double p[3]);

#endif  // VF_SIM_ARM_H_
