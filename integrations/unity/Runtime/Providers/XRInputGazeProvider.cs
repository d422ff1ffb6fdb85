using System.Collections.Generic;
using UnityEngine;
using UnityEngine.XR;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// Gaze from Unity's XR input, once a frame (XR input has no per-sample timestamps): the
    /// OpenXR eye gaze device (<c>XR_EXT_eye_gaze_interaction</c>: the OpenXR plugin's
    /// <c>EyeTrackingUsages.gazePosition</c> / <c>gazeRotation</c>, gaze = rotation * forward),
    /// else <c>CommonUsages.eyesData</c> (<see cref="Eyes"/>: the cyclopean ray of both eyes, or
    /// the fixation point). Both are in tracking space; the sample is brought into the head frame
    /// with the HMD's centre-eye pose of the same frame, so the XR camera must be driven by that
    /// pose (a TrackedPoseDriver on the centre eye, the default XR Origin set-up).
    /// </summary>
    public sealed class XRInputGazeProvider : IGazeProvider
    {
        // The OpenXR plugin's EyeTrackingUsages, by name, so the package needs no OpenXR reference.
        static readonly InputFeatureUsage<Vector3> GazePosition = new InputFeatureUsage<Vector3>("gazePosition");
        static readonly InputFeatureUsage<Quaternion> GazeRotation = new InputFeatureUsage<Quaternion>("gazeRotation");

        readonly List<InputDevice> devices = new List<InputDevice>();

        public void Poll(double now, List<GazeSample> samples)
        {
            var zero = Vector3.zero;
            InputDevice hmd = InputDevices.GetDeviceAtXRNode(XRNode.CenterEye);
            Vector3 hp;
            Quaternion hq;
            if (!hmd.isValid || !TryPose(hmd, CommonUsages.centerEyePosition, CommonUsages.centerEyeRotation, out hp, out hq))
            {
                samples.Add(new GazeSample(now, zero, zero, false));
                return;
            }
            Vector3 origin, direction;
            bool valid;
            if (!TryGaze(hmd, out origin, out direction, out valid))
            {
                samples.Add(new GazeSample(now, zero, zero, false));
                return;
            }
            var inv = Quaternion.Inverse(hq);
            samples.Add(new GazeSample(now, inv * (origin - hp), inv * direction, valid));
        }

        static bool TryPose(InputDevice d, InputFeatureUsage<Vector3> pu, InputFeatureUsage<Quaternion> ru,
                            out Vector3 p, out Quaternion q)
        {
            q = Quaternion.identity;
            return d.TryGetFeatureValue(pu, out p) & d.TryGetFeatureValue(ru, out q);
        }

        /// <summary>The world (tracking space) gaze ray of the first eye-tracking device that has one.</summary>
        bool TryGaze(InputDevice hmd, out Vector3 origin, out Vector3 direction, out bool valid)
        {
            InputDevices.GetDevicesWithCharacteristics(InputDeviceCharacteristics.EyeTracking, devices);
            devices.Add(hmd); // some runtimes put eyesData on the HMD itself
            foreach (var d in devices)
            {
                Quaternion r;
                if (TryPose(d, GazePosition, GazeRotation, out origin, out r))
                {
                    direction = r * Vector3.forward;
                    valid = Tracked(d);
                    return true;
                }
                Eyes eyes;
                if (d.TryGetFeatureValue(CommonUsages.eyesData, out eyes) && TryEyes(eyes, out origin, out direction))
                {
                    valid = Tracked(d);
                    return true;
                }
            }
            origin = direction = Vector3.zero;
            valid = false;
            return false;
        }

        /// <summary>The device's own tracking flags, where it reports them.</summary>
        static bool Tracked(InputDevice d)
        {
            bool tracked;
            if (d.TryGetFeatureValue(CommonUsages.isTracked, out tracked) && !tracked) return false;
            InputTrackingState state;
            if (d.TryGetFeatureValue(CommonUsages.trackingState, out state))
            {
                var need = InputTrackingState.Position | InputTrackingState.Rotation;
                return (state & need) == need;
            }
            return true;
        }

        /// <summary>The cyclopean ray of both eyes (mean origin, normalized sum of the unit
        /// directions, as Tobii's combined ray), else the ray to the fixation point.</summary>
        static bool TryEyes(Eyes eyes, out Vector3 origin, out Vector3 direction)
        {
            Vector3 lp, rp, fix;
            Quaternion lq, rq;
            bool positions = eyes.TryGetLeftEyePosition(out lp) & eyes.TryGetRightEyePosition(out rp);
            origin = (lp + rp) * 0.5f;
            direction = Vector3.zero;
            if (!positions) return false;
            if (eyes.TryGetLeftEyeRotation(out lq) & eyes.TryGetRightEyeRotation(out rq))
            {
                direction = (lq * Vector3.forward + rq * Vector3.forward).normalized;
                return true;
            }
            if (eyes.TryGetFixationPoint(out fix))
            {
                direction = (fix - origin).normalized;
                return true;
            }
            return false;
        }
    }
}
